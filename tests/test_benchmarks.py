"""The benchmark peers fly what rlvsim flies, and the harness reports what it should.

Like-for-like comparisons (docs/benchmarks.md, "How the peers were verified"):

* the NumPy loop and rlvsim on 0.5 s of case 1 with CAFHC: the same equations, the
  same RK4, the same operations up to their order, so the difference is round-off.
  Observed: attitude 2e-16 rad, body rates 3e-16 rad/s, deflections and commands
  1.5e-15 rad. Asserted: 1e-12, which leaves room for a different order of operations
  in rlvsim's engine (the closed loop is stable and amplifies round-off little over
  0.5 s) and still fails on any wrong term: the smallest terms of the loop (the 20 %
  perturbation, the 0.35 deg/s^2 disturbance bias) move the attitude by more than 1e-9
  rad within 0.1 s.
* solve_ivp (RK45, rtol 1e-10) and rlvsim: the integrators differ, so the difference is
  the larger of their truncation errors. At 1 ms both are at round-off for this slow
  attitude motion (one RK45 step per sample suffices; observed 2e-16 rad), but only
  the solver tolerance bounds it: asserted 1e-9.
* JSBSim and rlvsim flying the plant for 2 s on a rotating WGS-84 Earth: at t = 0 the
  forces and moments agree to 1e-13 once JSBSim's air density is used; JSBSim's
  density is 4.2e-5 lower (its atmosphere is evaluated at the radial height above the
  ellipsoid, 0.21 m above the geodetic one here, -2.6e-5; and its atmosphere constants,
  M0 = 28.9645, -1.6e-5). Flown with its own atmosphere the trajectories differ at
  that level (roll 6e-5 rad after 2 s of a 1.5-rad roll); with rlvsim's density scaled
  to JSBSim's they agree to 1e-7 rad (JSBSim's Adams-Bashforth 4 against RK4 and the
  initial-condition round trip through JSBSim's English units).
"""

from __future__ import annotations

import json
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from benchmarks import harness, workloads  # noqa: E402
from benchmarks.common import scenario_with  # noqa: E402
from benchmarks.peers import numpy_loop, scipy_ivp  # noqa: E402

CASE1_SPAN_S = 0.5


@pytest.fixture(scope="module")
def case1_rlvsim():
    """rlvsim's records of 0.5 s of case 1 with CAFHC, by name (SI)."""
    from rlvsim.sim.closed_loop import run

    sc = scenario_with("case1", CASE1_SPAN_S)
    rec = run(workloads.closed_loop_inputs(sc, "cafhc"))
    t, meas, u, ok = rec.time, rec.outputs, rec.plant_input, rec.valid
    assert int(rec.status) == 0 and bool(np.all(np.asarray(ok)))
    return {
        "time": np.asarray(t),
        "attitude": np.stack([np.asarray(meas.roll), np.asarray(meas.pitch), np.asarray(meas.yaw)], axis=-1),
        "body_rate": np.asarray(meas.omega_BI_B),
        "deflection": np.asarray(meas.deflection),
        "deflection_command": np.asarray(u.deflection_command),
    }


@pytest.fixture(scope="module")
def case1_model():
    return numpy_loop.Case1Model.from_scenario(scenario_with("case1", CASE1_SPAN_S))


def _max_differences(history, ref) -> dict[str, float]:
    assert np.array_equal(history.time, ref["time"])
    return {
        name: float(np.max(np.abs(getattr(history, name) - ref[name])))
        for name in ("attitude", "body_rate", "deflection", "deflection_command")
    }


def test_reference_run_is_not_trivial(case1_rlvsim):
    """The comparisons below would be vacuous on a run that does nothing."""
    ref = case1_rlvsim
    assert ref["time"][-1] == pytest.approx(CASE1_SPAN_S)
    assert np.ptp(ref["attitude"], axis=0).min() > 1e-4  # every channel moves (rad)
    assert np.abs(ref["body_rate"]).max() > 1e-2  # rad/s
    assert np.abs(ref["deflection"][1:]).min(axis=0).max() > 1e-3  # the controller deflects (rad)
    assert np.abs(ref["deflection_command"]).max() < math.radians(20.0)


def test_numpy_loop_matches_rlvsim_to_round_off(case1_model, case1_rlvsim):
    diffs = _max_differences(numpy_loop.simulate(case1_model), case1_rlvsim)
    assert diffs["attitude"] < 1e-12, diffs
    assert diffs["body_rate"] < 1e-12, diffs
    assert diffs["deflection"] < 1e-12, diffs
    assert diffs["deflection_command"] < 1e-12, diffs


def test_numpy_loop_detects_a_missing_term(case1_model, case1_rlvsim):
    """Without the disturbance (its smallest term) the NumPy loop leaves the 1e-12 band at once."""
    import dataclasses

    m = dataclasses.replace(case1_model, d_bias=np.zeros(3), d_amplitude=np.zeros(3))
    diffs = _max_differences(numpy_loop.simulate(m, 0.1), {k: v[:11] for k, v in case1_rlvsim.items()})
    assert diffs["attitude"] > 1e-9, diffs


def test_numpy_loop_gains_match_rlvsim():
    """P_i B_i from the peer's own Lyapunov solve equal rlvsim's Riccati set-up."""
    from rlvsim.sim.run import controller_params

    sc = scenario_with("case1")
    _, cparams = controller_params(sc, "cafhc")
    m = numpy_loop.Case1Model.from_scenario(sc)
    np.testing.assert_allclose(m.PB, np.asarray(cparams.gains.PB), rtol=1e-13, atol=0.0)
    np.testing.assert_allclose(m.centres, np.asarray(cparams.sets.centres), rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(m.widths, np.asarray(cparams.sets.widths), rtol=1e-15, atol=0.0)


def test_scipy_ivp_matches_rlvsim_to_solver_tolerance(case1_model, case1_rlvsim):
    diffs = _max_differences(scipy_ivp.simulate(case1_model), case1_rlvsim)
    assert diffs["attitude"] < 1e-9, diffs
    assert diffs["body_rate"] < 1e-9, diffs
    assert diffs["deflection"] < 1e-9, diffs
    assert diffs["deflection_command"] < 1e-9, diffs


# ----------------------------------------------------------------------------- JSBSim
def test_aircraft_file_is_generated_from_the_vehicle_file():
    from benchmarks.peers.jsbsim import aircraft_xml

    assert aircraft_xml.aircraft_path().read_text() == aircraft_xml.aircraft_xml(), (
        "run `python -m benchmarks.peers.jsbsim` to regenerate the JSBSim aircraft"
    )


@pytest.fixture(scope="module")
def jsbsim_flights():
    pytest.importorskip("jsbsim", reason="the JSBSim peer needs the jsbsim package (pip install jsbsim)")
    from benchmarks.peers import jsbsim as peer

    sc = peer.load_benchmark_scenario(2.0)
    ic = peer.initial_condition_of(sc)
    fdm = peer.start(ic)
    ratio = peer.density_ratio(fdm, sc)
    flown = peer.fly(fdm, 2.0, record_every=10)
    return {
        "scenario": sc,
        "ic": ic,
        "density_ratio": ratio,
        "jsbsim": flown,
        "rlvsim": peer.rlvsim_flight(sc),
        "rlvsim_jsbsim_density": peer.rlvsim_flight(sc, ratio),
    }


def _jsbsim_diff(js, ours, name):
    d = js[name] - ours[name]
    if name in ("yaw", "longitude"):
        d = (d + np.pi) % (2.0 * np.pi) - np.pi
    return float(np.max(np.abs(d)))


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")  # jsbsim's get_J returns np.matrix
def test_jsbsim_model_matches_rlvsim_at_the_start(jsbsim_flights):
    """Mass, inertia, air data, forces and moments of the generated aircraft at t = 0."""
    from benchmarks.peers import jsbsim as peer
    from rlvsim._pytree import replace
    from rlvsim.dynamics.rigid_body import evaluate, plant_input
    from rlvsim.units import FT, LBF, SLUG

    sc, ic = jsbsim_flights["scenario"], jsbsim_flights["ic"]
    fdm = peer.start(ic)
    assert fdm["inertia/mass-slugs"] * SLUG == pytest.approx(float(sc.vehicle.mass.mass), rel=1e-14)
    inertia = np.asarray(fdm.get_mass_balance().get_J()) * SLUG * FT**2
    np.testing.assert_allclose(inertia, np.asarray(sc.vehicle.mass.inertia), rtol=0.0, atol=1e-9)
    ratio = jsbsim_flights["density_ratio"]
    assert -6e-5 < ratio - 1.0 < -3e-5  # the documented difference of JSBSim's atmosphere
    p = replace(sc.plant_params(), density_scale=ratio)
    x0 = sc.initial_state()
    _, out = evaluate(0.0, x0, plant_input(deflection_command=x0.deflection), p)
    force = np.array([fdm[f"forces/fb{a}-aero-lbs"] for a in "xyz"]) * LBF
    moment = np.array([fdm[f"moments/{a}-aero-lbsft"] for a in "lmn"]) * LBF * FT
    np.testing.assert_allclose(force, np.asarray(out.aero_force_B), rtol=1e-11)
    np.testing.assert_allclose(moment, np.asarray(out.aero_moment_B), rtol=1e-11)
    assert fdm["aero/alpha-rad"] == pytest.approx(float(out.alpha), abs=1e-14)
    assert fdm["aero/beta-rad"] == pytest.approx(float(out.beta), abs=1e-14)
    assert fdm["accelerations/gravity-ft_sec2"] * FT == pytest.approx(float(out.gravity), rel=1e-10)


def test_jsbsim_trajectory_matches_rlvsim_up_to_its_atmosphere(jsbsim_flights):
    js, ours = jsbsim_flights["jsbsim"], jsbsim_flights["rlvsim"]
    assert np.allclose(js["time"], ours["time"], atol=1e-9)
    assert np.ptp(ours["roll"]) > 1.0 and np.ptp(ours["p_inertial"]) > 1.0  # a real manoeuvre
    # 4.2e-5 less density: the roll rate (1.4 rad/s after 2 s) 4.2e-5 relative lower
    p_end = ours["p_inertial"][-1]
    assert 2e-5 < (p_end - js["p_inertial"][-1]) / p_end < 8e-5
    for name, tol in (
        ("roll", 2e-4),
        ("pitch", 2e-5),
        ("yaw", 2e-5),
        ("p_inertial", 2e-4),
        ("q_inertial", 2e-5),
        ("r_inertial", 2e-5),
        ("alpha", 1e-4),
        ("beta", 5e-5),
        ("altitude", 5e-3),
    ):
        assert _jsbsim_diff(js, ours, name) < tol, name


def test_jsbsim_trajectory_matches_rlvsim_with_the_same_density(jsbsim_flights):
    js, ours = jsbsim_flights["jsbsim"], jsbsim_flights["rlvsim_jsbsim_density"]
    # observed: angles <= 9e-8 rad, rates <= 5e-8 rad/s, altitude 3e-7 m, NED velocity 6e-7 m/s
    tolerances = {
        "roll": 5e-7,
        "pitch": 5e-7,
        "yaw": 5e-7,
        "alpha": 2e-7,
        "beta": 2e-7,
        "p_inertial": 2e-7,
        "q_inertial": 2e-7,
        "r_inertial": 2e-7,
        "altitude": 2e-6,
        "v_north": 3e-6,
        "v_east": 3e-6,
        "v_down": 3e-6,
        "latitude": 1e-12,
        "longitude": 1e-12,
    }
    diffs = {name: _jsbsim_diff(js, ours, name) for name in tolerances}
    assert all(diffs[n] < tol for n, tol in tolerances.items()), diffs


# ----------------------------------------------------------------------------- harness
def test_scenario_writer_round_trips_case1():
    from rlvsim.config import load_toml
    from rlvsim.scenario import resolve_scenario_path

    data = load_toml(resolve_scenario_path("case1"))
    assert tomllib.loads(workloads._toml_dumps(data)) == data


def test_a_workload_without_its_package_is_skipped(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "jsbsim" else real(name, *a))
    w = {x.name: x for x in harness.WORKLOADS}["peer_jsbsim"]
    record = harness.run_workload(w, quick=True)
    assert record["skipped"].startswith("jsbsim not installed") and "results" not in record
    assert harness.summary_rows(record) == [("skipped", record["skipped"], "")]


def test_ratios_are_peer_over_rlvsim():
    records = [
        {"name": "closed_loop_warm", "results": {"samples_per_s": 2000.0}},
        {"name": "peer_numpy_loop", "results": {"samples_per_s": 100.0}},
    ]
    harness.add_ratios(records)
    assert records[1]["results"]["ratio_to_rlvsim"] == pytest.approx(0.05)
    assert records[1]["results"]["rlvsim_samples_per_s"] == 2000.0


def _check_record(rec: dict) -> dict:
    assert "error" not in rec, rec.get("error")
    for key in (
        "name",
        "description",
        "arguments",
        "results",
        "peak_rss_mib",
        "rss_after_import_mib",
        "workload_wall_s",
        "process_wall_s",
    ):
        assert key in rec, key
    assert 50.0 < rec["rss_after_import_mib"] <= rec["peak_rss_mib"] < 16 * 1024
    return rec["results"]


def test_quick_harness_writes_the_report(tmp_path):
    """Two cheap workloads through the real subprocess machinery (about 15 s)."""
    from rich.console import Console

    path = tmp_path / "bench.json"
    report = harness.main(
        str(path),
        quick=True,
        only=["plant_single", "peer_numpy_loop"],
        console=Console(file=open(tmp_path / "table.txt", "w")),
    )
    assert json.loads(path.read_text()) == report
    assert report["schema"] == harness.SCHEMA and report["quick"] is True
    m = report["machine"]
    for key in ("cpu_model", "logical_cores", "usable_cores", "date_utc", "versions"):
        assert m[key], key
    assert set(m["versions"]) >= {"jax", "jaxlib", "numpy", "jsbsim"} and m["versions"]["jax"]
    by = {r["name"]: r for r in report["workloads"]}
    assert list(by) == ["plant_single", "peer_numpy_loop"]
    plant = _check_record(by["plant_single"])
    assert plant["finite"] and plant["n_steps"] == 500
    assert plant["steps_per_s"] == pytest.approx(plant["n_steps"] / plant["wall_s"])
    assert 1e3 < plant["steps_per_s"] < 1e8
    peer = _check_record(by["peer_numpy_loop"])
    assert peer["wall_25s_s"] == pytest.approx(peer["wall_s"] * 25.0 / peer["duration_s"])
    assert "ratio_to_rlvsim" not in peer  # no rlvsim closed-loop run to compare with in this subset
    table = (tmp_path / "table.txt").read_text()
    assert "plant_single" in table and "peer_numpy_loop" in table
    markdown = harness.markdown_table(report).splitlines()
    assert len(markdown) == 2 + 2 + 2  # header, two rows per workload
    assert markdown[2].startswith("| plant_single | RK4 steps per second |")


def test_every_measure_is_paired_with_the_baselines_by_its_rows_fields():
    """``against_baseline``: a measure of a list's row pairs with the baseline's row of the
    same fields (batch 64 with batch 64, whatever the order), inputs such as ``duration_s``
    are not measures, and the ratio is now over then."""

    def report(batches, cpu="cpu A"):
        return {
            "machine": {"cpu_model": cpu, "git_commit": "abc", "date_utc": "2026"},
            "workloads": [
                {
                    "name": "campaign",
                    "results": {
                        "duration_s": 0.2,
                        "paper_duration_s": 25.0,
                        "batches": batches,
                        "best_runs_per_min_25s": 10.0,
                    },
                    "peak_rss_mib": 100.0,
                },
                {"name": "plant_single", "error": "failed"},
            ],
        }

    then = report([{"batch": 1, "runs_per_min_25s": 2.0}, {"batch": 64, "runs_per_min_25s": 8.0, "wall_s": 1.0}])
    now = report([{"batch": 64, "runs_per_min_25s": 32.0, "wall_s": 0.5}, {"batch": 4, "runs_per_min_25s": 5.0}])
    assert harness.measures(now["workloads"][0]) == {
        "batches[batch=64].runs_per_min_25s": 32.0,
        "batches[batch=64].wall_s": 0.5,
        "batches[batch=4].runs_per_min_25s": 5.0,
        "best_runs_per_min_25s": 10.0,
        "peak_rss_mib": 100.0,
    }
    against = harness.against_baseline(now, then, "base.json")
    ratios = {r["measure"]: r["ratio"] for r in against["rows"]}
    assert ratios == {
        "batches[batch=64].runs_per_min_25s": 4.0,
        "batches[batch=64].wall_s": 0.5,
        "best_runs_per_min_25s": 1.0,
        "peak_rss_mib": 1.0,
    }
    assert against["same_cpu_model"] and against["commit"] == "abc"
    assert not harness.against_baseline(now, report([], cpu="cpu B"), "b.json")["same_cpu_model"]


def test_a_row_that_names_no_controller_pairs_with_one_that_does_through_its_workload():
    """An older report's gradient rows name no controller (the workload's was the only
    one); a newer one's do: a row takes a missing identifying field from around it."""

    def report(rows):
        return {"machine": {}, "workloads": [{"name": "gradient", "results": {"controller": "pid", "rows": rows}}]}

    then = report([{"horizon_s": 1.0, "mode": "reverse", "gradient_compile_s": 10.0}])
    now = report(
        [
            {"controller": "pid", "horizon_s": 1.0, "mode": "reverse", "gradient_compile_s": 5.0},
            {"controller": "cafhc", "horizon_s": 1.0, "mode": "reverse", "gradient_compile_s": 20.0},
        ]
    )
    against = harness.against_baseline(now, then, "base.json")
    assert {r["measure"]: r["ratio"] for r in against["rows"]} == {
        "rows[controller=pid,horizon_s=1.0,mode=reverse].gradient_compile_s": 0.5
    }


def test_campaign_alongside_flies_both_versions_side_by_side():
    """``campaign_alongside`` against this checkout itself (as the older version): both
    fly, in processes of their own, and the ratio of two equal versions is near 1."""
    r = workloads.campaign_alongside(
        str(REPO_ROOT), controllers=("pid",), batch_sizes=(2,), duration_s=0.05, repeats=3, rounds=1, float32=False
    )
    (row,) = r["controllers"]
    assert row["controller"] == "pid" and row["best_batch"] == row["alongside_best_batch"] == 2
    assert row["runs_per_min_25s"] > 0 and row["alongside_runs_per_min_25s"] > 0
    assert 0.1 < row["ratio"] < 10.0  # the same program both sides: a ratio far from 1 means different work
    assert row["ratio"] == pytest.approx(row["runs_per_min_25s"] / row["alongside_runs_per_min_25s"])
    assert r["alongside_rlvsim"] == r["this_rlvsim"]
    assert workloads.campaign_alongside(None)["skipped"].startswith("no older version given")
    with pytest.raises(ValueError, match="not an rlvsim checkout"):
        workloads.campaign_alongside(str(REPO_ROOT / "docs"))


@pytest.mark.benchmark
def test_quick_harness_runs_every_workload(tmp_path, monkeypatch):
    """Every workload through the harness at its smoke size (``Workload.smoke``: the
    smallest arguments that still run each part of it; a check of the harness, not a
    measurement): every workload reports."""
    from rich.console import Console

    pytest.importorskip("jsbsim", reason="the JSBSim peer needs the jsbsim package (pip install jsbsim)")
    monkeypatch.setenv("RLVSIM_BENCH_ALONGSIDE", str(REPO_ROOT))  # this checkout as the older version

    report = harness.main(
        str(tmp_path / "bench.json"), smoke=True, console=Console(file=open(tmp_path / "table.txt", "w"))
    )
    assert report["smoke"] is True and report["quick"] is False
    by = {r["name"]: _check_record(r) for r in report["workloads"]}
    assert list(by) == list(harness.WORKLOAD_NAMES)
    for r in report["workloads"]:  # each ran with its smoke arguments
        assert r["arguments"] == json.loads(
            json.dumps(harness.arguments(harness.WORKLOADS[harness.WORKLOAD_NAMES.index(r["name"])], smoke=True))
        ), r["name"]
    assert by["plant_batched"]["us_per_run_step"] > 0 and by["plant_batched"]["finite"]
    assert by["closed_loop_warm"]["completed"] and by["closed_loop_warm"]["fuzzy_sets_per_input"] == 5
    cold = by["closed_loop_cold"]
    assert cold["empty_cache_cache_files_after"] >= 1 and "case1_cafhc.nc" in cold["outputs"]
    assert cold["child_peak_rss_mib"] > 50.0
    assert cold["first_call_s"] > cold["warm_call_s"] > 0 and cold["first_to_warm"] > 1.0
    ph = cold["first_call_phases_s"]
    assert ph["trace_s"] > 0 and ph["lower_s"] > 0 and ph["compile_or_load_s"] >= ph["cache_load_s"] > 0
    assert by["campaign_alongside"]["controllers"][0]["ratio"] > 0
    f32 = by["float32"]
    assert f32["speed"][0]["float32_to_float64"] > 0 and 0 < f32["paper_largest_relative_difference"] < 0.05
    assert f32["nesc"] and all(n["float32"]["status"] == "COMPLETED" for n in f32["nesc"].values())
    assert [b["batch"] for b in by["campaign"]["batches"]] == [1, 4]
    assert all(b["completed"] == b["batch"] for b in by["campaign"]["batches"])
    for name in ("peer_jsbsim", "peer_numpy_loop", "peer_scipy_ivp"):
        assert by[name]["ratio_to_rlvsim"] > 0, name


def test_evaluate_suite_resumes_its_ledger_after_a_cut_off(tmp_path, monkeypatch):
    """``evaluate_suite(resume=True)``: each case's wall time is kept as it completes; run
    again, a complete case is re-opened, not counted twice; a store left unfinished by a
    cut-off is deleted and flown whole again. ``evaluate`` is replaced by one that
    "flies" a case by creating its store, so that only the ledger is tested here."""
    import rlvsim.campaign.evaluate as ev_mod

    flown = []

    def fake_evaluate(suite, controllers, out, *, on_case=None, **kw):
        cases = []
        for entry, level in suite.cases():
            path = Path(out) / "stores" / f"{entry.name}@{level}.zarr"
            reopened = path.exists()
            if not reopened:
                path.mkdir(parents=True)
                flown.append(path.name)
            cases.append(
                ev_mod.CaseStore(
                    entry=entry.name,
                    level=level,
                    without=None,
                    store=str(path),
                    wall_s=0.01 if reopened else 10.0 + len(cases),
                )
            )
            on_case(cases[-1])
        return ev_mod.Evaluation(
            suite=suite.name, controllers=list(controllers), out=str(out), cases=cases, wall_s=0.0, runs=0
        )

    monkeypatch.setattr(ev_mod, "evaluate", fake_evaluate)
    args = dict(controllers=("pid",), entries=("case2",), runs=2, ablation=False, out=str(tmp_path), resume=True)
    first = workloads.evaluate_suite(**args)
    assert sorted(flown) == ["case2@degraded.zarr", "case2@flight.zarr", "case2@ideal.zarr"]
    assert first["segments"] == 1 and first["case_wall_s"] == {
        "case2@ideal": 10.0,
        "case2@flight": 11.0,
        "case2@degraded": 12.0,
    }
    assert first["wall_s"] >= 0.0 and first["runs_flown"] == 1 + 2 + 2

    # a cut-off while flying case2@flight: its store is there, the ledger has no time for it
    ledger = json.loads((tmp_path / workloads.LEDGER).read_text())
    del ledger["cases"]["case2@flight"]
    (tmp_path / workloads.LEDGER).write_text(json.dumps(ledger))
    flown.clear()
    second = workloads.evaluate_suite(**args)
    assert flown == ["case2@flight.zarr"]  # deleted as unfinished, flown whole again
    assert second["segments"] == 2 and second["case_wall_s"]["case2@flight"] == 11.0
    assert second["case_wall_s"]["case2@ideal"] == 10.0  # its first time, not the re-opening's
    segs = json.loads((tmp_path / workloads.LEDGER).read_text())["segments"]
    assert [g["cases_flown"] for g in segs] == [3, 1] and segs[1]["reopened_s"] == pytest.approx(0.02)
    assert second["wall_s"] == pytest.approx(sum(g["counted_s"] for g in segs))

    with pytest.raises(ValueError, match="made with arguments"):
        workloads.evaluate_suite(**{**args, "runs": 3})
    with pytest.raises(ValueError, match="resume needs out"):
        workloads.evaluate_suite(**{**args, "out": None})


def test_the_pages_recorded_baseline_is_the_report_on_record():
    """docs/benchmarks.md's "The recorded baseline" is ``python -m benchmarks --markdown``
    of ``benchmarks/results/baseline.json`` (the report that later runs compare with):
    no number of it typed by hand."""
    report = json.loads(harness.BASELINE_REPORT.read_text())
    page = (REPO_ROOT / "docs" / "benchmarks.md").read_text()
    assert harness.machine_line(report) in page
    assert harness.markdown_table(report) in page
    assert not report["smoke"] and not report["quick"] and "against_baseline" not in report

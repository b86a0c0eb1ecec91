"""Dispersion campaigns: files, draws, the kernel, the store, Dask, resume, replay, report."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rlvsim.campaign.draws import draws_si, in_file_units
from rlvsim.campaign.execute import run_campaign
from rlvsim.campaign.spec import campaign_from_dict, load_campaign
from rlvsim.campaign.store import CampaignStore
from rlvsim.config import InputError, load_toml

SMALL = Path(__file__).parent / "data" / "campaign_small.toml"
D2R = math.pi / 180.0


def small_data() -> dict:
    return load_toml(SMALL)


def small(**changes) -> object:
    data = small_data()
    for key, value in changes.items():
        data["campaign"][key] = value
    return campaign_from_dict(data, base_dir=SMALL.parent, source=str(SMALL))


def store_arrays(path) -> dict:
    store = CampaignStore.open(path)
    return {name: np.asarray(arr[...]) for name, arr in store.group.arrays()}


def same(a, b) -> bool:
    nan_ok = a.dtype.kind == "f" and b.dtype.kind == "f"
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=nan_ok)


def assert_same_store(a, b):
    xa, xb = store_arrays(a), store_arrays(b)
    assert sorted(xa) == sorted(xb)
    for name in xa:
        assert same(xa[name], xb[name]), name
    sa, sb = CampaignStore.open(a).attrs, CampaignStore.open(b).attrs
    assert sa == sb


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small campaign, chunks of 4, in this process."""
    path = tmp_path_factory.mktemp("ref") / "store"
    summary = run_campaign(small(), path, workers=0, progress=False)
    assert summary.chunks_computed == 3
    return path


# ----------------------------------------------------------------------------- files


def _bad(mutate, match):
    data = small_data()
    mutate(data)
    with pytest.raises(InputError, match=match):
        campaign_from_dict(data, base_dir=SMALL.parent, source="bad.toml")


@pytest.mark.parametrize(
    "mutate, match",
    [
        (
            lambda d: d["dispersion"][0].update(target="vehicle.aero.Cm_alfa"),
            r"dispersion\[0\]\.target: unknown target 'vehicle.aero.Cm_alfa'; allowed: vehicle\.aero\.<CL0\|",
        ),
        (lambda d: d["dispersion"][2].update(unit="km"), r"dispersion\[2\]\.unit: 'km' is not a unit of angle"),
        (
            lambda d: d["dispersion"][0].update(unit="deg"),
            r"dispersion\[0\]\.unit: 'deg' is not a unit of dimensionless",
        ),
        (lambda d: d["dispersion"][0].pop("sigma"), r"dispersion\[0\]\.sigma: required for a normal distribution"),
        (lambda d: d["dispersion"][1].update(low=5.0), r"low must be < high"),
        (lambda d: d["dispersion"][1].update(sigma=1.0), r"sigma: not a parameter of a uniform distribution"),
        (lambda d: d["dispersion"][3].update(low=-0.5), r"atmosphere.density_scale would reach -0.5"),
        (
            lambda d: d["dispersion"].append(
                {"target": "initial.altitude", "mode": "offset", "distribution": "normal", "sigma": 10.0, "unit": "km"}
            ),
            r"initial.altitude would reach .*allowed: -5000\.\.1e\+06; use a truncated_normal",
        ),
        (
            lambda d: d["dispersion"].append(
                {
                    "target": "vehicle.aero.Cl_p",
                    "mode": "relative",
                    "distribution": "normal",
                    "sigma": 1.0,
                    "unit": "percent",
                }
            ),
            r"vehicle.aero.Cl_p is 0 in the base scenario.*use mode = \"offset\"",
        ),
        (lambda d: d["dispersion"].append(dict(d["dispersion"][0])), r"'vehicle.aero.Cm_alpha' is dispersed twice"),
        (
            lambda d: d["dispersion"].append(
                {"target": "initial.airspeed", "mode": "offset", "distribution": "normal", "sigma": 1.0, "unit": "m/s"}
            ),
            r"does not give its speed as airspeed; disperse initial.mach",
        ),
        (lambda d: d["fault"][1]["effectiveness"].update(high=1.5), r"fault\[1\]\.effectiveness: draws would reach"),
        (
            lambda d: d["fault"][0].update(effectiveness={"distribution": "uniform", "low": 0, "high": 1, "unit": "1"}),
            r"effectiveness: not used by a stuck fault",
        ),
        (lambda d: d["fault"].append(dict(d["fault"][0])), r"fault\[2\]\.surface: elevator has a fault already"),
        (
            lambda d: d["fault"][0].update(probability=1.5),
            r"fault\[0\]\.probability: 1\.5 \(float\) is not allowed; allowed: less than or equal to 1",
        ),
        (lambda d: d["campaign"].update(controllers=["mpc"]), r"campaign.controllers\[0\]: unknown controller 'mpc'"),
        (lambda d: d["campaign"].update(runs=0), r"campaign\.runs"),
        (lambda d: d["campaign"].update(seeds=3), r"campaign\.seeds: unknown key; allowed keys here: name, "),
        (
            lambda d: d["campaign"].update(scenario="case9"),
            r"campaign\.scenario: 'case9' is not a shipped scenario; allowed: case1, .*case2",
        ),
        (
            lambda d: d["output"].update(history_interval={"value": 0.015, "unit": "s"}),
            r"output.history_interval: must be a whole multiple",
        ),
        (
            lambda d: d["dispersion"].append(
                {
                    "target": "vehicle.mass.Jxx",
                    "mode": "relative",
                    "distribution": "uniform",
                    "low": -90.0,
                    "high": 900.0,
                    "unit": "percent",
                }
            ),
            r"the inertia tensor is not physical",
        ),
    ],
)
def test_invalid_campaign_files_are_refused(mutate, match):
    _bad(mutate, match)


def test_cli_refuses_a_bad_file_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from rlvsim.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.read_text().replace('target = "vehicle.mass.Jyy"', 'target = "vehicle.mass.Jyyy"'))
    res = CliRunner().invoke(app, ["campaign", "run", str(bad), "--store", str(tmp_path / "s")])
    assert res.exit_code == 2
    assert "dispersion[1].target: unknown target 'vehicle.mass.Jyyy'" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "s").exists()


def test_shipped_campaign_loads():
    c = load_campaign("case2_dispersed")
    assert c.runs == 1000 and c.scenario.name == "case2"
    assert "fault.elevator.effectiveness" in c.draw_names
    assert load_campaign("case2_dispersed", runs=10_000, metrics_only=True).spec.output.history_interval is None


# ----------------------------------------------------------------------------- draws


def test_draws_depend_only_on_seed_and_run_index():
    c = small()
    all_runs = draws_si(c, np.arange(10))
    assert np.array_equal(draws_si(c, [7, 3]), all_runs[[7, 3]])
    bigger = small(runs=1000)  # more runs in the campaign: the first ten draw the same
    assert np.array_equal(draws_si(bigger, np.arange(10)), all_runs)
    other = small(seed=12)
    continuous = [j for j, name in enumerate(c.draw_names) if not name.endswith(".active")]
    assert not np.any(draws_si(other, np.arange(10))[:, continuous] == all_runs[:, continuous])


def test_draws_follow_their_distributions():
    c = small(runs=20000)
    d = draws_si(c, np.arange(20000))
    names = c.draw_names
    cm = d[:, names.index("vehicle.aero.Cm_alpha")]
    assert abs(cm.mean()) < 0.003 and abs(cm.std() - 0.10) < 0.002  # normal, sigma 10 %
    jyy = d[:, names.index("vehicle.mass.Jyy")]
    assert jyy.min() >= -0.03 and jyy.max() <= 0.03 and abs(jyy.mean()) < 0.001
    pitch = d[:, names.index("initial.pitch")]
    assert pitch.min() >= -2 * D2R and pitch.max() <= 2 * D2R
    # truncated at 2 sigma: the variance of a normal truncated at +-2 sigma is 0.774 sigma^2
    assert abs(pitch.std() / D2R - math.sqrt(0.7737)) < 0.01
    active = d[:, names.index("fault.elevator.active")]
    assert set(np.unique(active)) == {0.0, 1.0} and abs(active.mean() - 0.5) < 0.015
    assert np.allclose(in_file_units(c, d)[:, 0], cm * 100.0)


# ----------------------------------------------------------------------------- plant faults


def test_stuck_surface_and_loss_of_effectiveness_in_the_plant():
    import jax.numpy as jnp

    from rlvsim._pytree import replace
    from rlvsim.dynamics.rigid_body import ActuatorFaults, evaluate, plant_input
    from rlvsim.scenario import load_scenario
    from rlvsim.sim.integrators import rk4_step

    sc = load_scenario("case2")
    p, x = sc.plant_params(False), sc.initial_state()
    x = replace(x, deflection=jnp.array([0.01, -0.02, 0.005]))
    faults = ActuatorFaults(
        onset_time=jnp.array([jnp.inf, 1.0, 1.0]),
        effectiveness=jnp.array([1.0, 1.0, 0.5]),
        stuck=jnp.array([0.0, 1.0, 0.0]),
    )
    pf = replace(p, faults=faults)
    u = plant_input(deflection_command=[0.05, 0.05, 0.05])
    before, _ = rk4_step(0.5, x, u, pf, 0.001)  # before the onset: the elevator moves
    after, _ = rk4_step(1.5, x, u, pf, 0.001)  # after: it stays where it was
    assert float(before.deflection[1]) != float(x.deflection[1])
    assert float(after.deflection[1]) == float(x.deflection[1])
    assert float(after.deflection[0]) == float(before.deflection[0]) != float(x.deflection[0])
    # loss of effectiveness: the rudder's aerodynamics see half its deflection
    _, out_fault = evaluate(1.5, x, u, pf)
    _, out_half = evaluate(1.5, replace(x, deflection=x.deflection * jnp.array([1.0, 1.0, 0.5])), u, p)
    np.testing.assert_allclose(out_fault.aero_moment_B, out_half.aero_moment_B, rtol=1e-13)
    assert float(out_fault.deflection[2]) == 0.005  # the recorded position is the surface's own
    _, out_early = evaluate(0.5, x, u, pf)
    _, out_healthy = evaluate(0.5, x, u, p)
    np.testing.assert_array_equal(out_early.aero_moment_B, out_healthy.aero_moment_B)


# ----------------------------------------------------------------------------- runs and store


def test_dispersions_are_really_applied(reference):
    from rlvsim.campaign.kernel import apply_draws, base_inputs

    c = small()
    ds = CampaignStore.open(reference).dataset().load()
    names = [str(n) for n in ds["draw"].values]
    draw = ds["draw_value"].values[0]
    used = ds["parameter_value"].values[0]
    nominal = base_inputs(c.scenario, with_perturbation=True)
    cm0 = float(nominal.plant.vehicle.aero.Cm_alpha)
    jyy0 = float(nominal.plant.vehicle.mass.inertia[1, 1])
    k = names.index
    np.testing.assert_allclose(
        used[:, k("vehicle.aero.Cm_alpha")], cm0 * (1 + draw[:, k("vehicle.aero.Cm_alpha")] / 100), rtol=1e-14
    )
    np.testing.assert_allclose(
        used[:, k("vehicle.mass.Jyy")], jyy0 * (1 + draw[:, k("vehicle.mass.Jyy")] / 100), rtol=1e-14
    )
    np.testing.assert_allclose(used[:, k("initial.pitch")], 15 * D2R + draw[:, k("initial.pitch")] * D2R, rtol=1e-14)
    np.testing.assert_array_equal(used[:, k("atmosphere.density_scale")], draw[:, k("atmosphere.density_scale")])
    np.testing.assert_allclose(
        used[:, k("disturbance.amplitude.pitch")], (0.75 + draw[:, k("disturbance.amplitude.pitch")]) * D2R, rtol=1e-14
    )
    active = draw[:, k("fault.elevator.active")] == 1
    assert 0 < active.sum() < 10
    onset = used[:, k("fault.elevator.onset")]
    assert np.all(np.isinf(onset[~active]))
    np.testing.assert_array_equal(onset[active], draw[active, k("fault.elevator.onset")])
    # the PyTrees of one run, rebuilt the kernel's way, hold the same numbers
    r, applied = apply_draws(c, nominal, draws_si(c, [3])[0])
    np.testing.assert_array_equal(np.asarray(applied), used[3])
    assert float(r.plant.vehicle.aero.Cm_alpha) == used[3, k("vehicle.aero.Cm_alpha")]
    # and they act: a stuck elevator holds its deflection after the onset
    t = ds["history_time"].values
    d_el = ds["deflection_deg"].values[0, :, :, 1]
    for run in np.flatnonzero(active):
        after = t > onset[run] + 1e-9
        assert np.ptp(d_el[run, after]) == 0.0
    free = np.flatnonzero(~active)[0]
    assert np.ptp(d_el[free, t > 0.2]) > 1e-3


def test_metrics_match_the_single_run_definitions(reference):
    from rlvsim.analysis.metrics import run_metrics
    from rlvsim.campaign.replay import replay_dataset, replay_run

    rep = replay_run(reference, 2)
    ds = replay_dataset(rep, "small")
    ds.attrs.update(status="COMPLETED", deflection_limit_deg=20.0)
    rows = run_metrics(ds, t_start=0.3)
    for i, row in enumerate(rows):
        assert row["max_abs_error_deg"] == pytest.approx(rep.stored["max_abs_error_deg"][i], rel=1e-12)
        assert row["rms_error_deg"] == pytest.approx(rep.stored["rms_error_deg"][i], rel=1e-9)
        assert row["max_abs_deflection_deg"] == pytest.approx(rep.stored["max_abs_deflection_deg"][i], rel=1e-12)


def test_replayed_run_equals_stored(reference, tmp_path):
    from typer.testing import CliRunner

    from rlvsim.cli import app

    res = CliRunner().invoke(app, ["campaign", "replay", str(reference), "5", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "reproduces the stored run exactly" in res.output
    assert (tmp_path / "small_run5_cafhc.nc").is_file()
    res = CliRunner().invoke(app, ["campaign", "replay", str(reference), "10"])
    assert res.exit_code == 2 and "RUN: 10 is out of range; allowed: 0..9" in res.output


def test_replay_out_stays_inside_out_whatever_the_campaign_name(reference, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from rlvsim.cli import app

    opened = CampaignStore.open.__func__

    def open_renamed(cls, path):
        store = opened(cls, path)
        store.attrs = {**store.attrs, "campaign": "../../evil/name"}
        return store

    monkeypatch.setattr(CampaignStore, "open", classmethod(open_renamed))
    out = tmp_path / "a" / "out"
    res = CliRunner().invoke(app, ["campaign", "replay", str(reference), "5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert [p.name for p in tmp_path.rglob("*.nc")] == ["evil_name_run5_cafhc.nc"]
    assert (out / "evil_name_run5_cafhc.nc").is_file()


def test_determinism_across_chunk_sizes(reference, tmp_path):
    run_campaign(small(), tmp_path / "c6", workers=0, chunk_size=6, progress=False)
    ref, other = store_arrays(reference), store_arrays(tmp_path / "c6")
    for name in ref:
        if name != "run":
            assert same(ref[name], other[name]), name


def test_resume_after_sigkill_gives_an_identical_store(tmp_path):
    file = tmp_path / "campaign.toml"
    file.write_text(SMALL.read_text().replace("runs = 10", "runs = 24").replace("chunk_size = 4", "chunk_size = 2"))
    ref = tmp_path / "ref"
    run_campaign(load_campaign(file), ref, workers=0, progress=False)
    path = tmp_path / "killed"
    cmd = [sys.executable, "-m", "rlvsim", "campaign", "run", str(file), "--store", str(path), "--workers", "0"]
    # the campaign process with the Dask workers' XLA settings (one thread; a key of their own in
    # the compilation cache): its store must still equal the in-process one bit for bit, and the
    # kernel it compiles (chunks of 2 fly in 4 lanes, as chunks of 4 do) is in the module's cache
    # when the two-worker test below starts its workers
    from rlvsim.campaign.execute import worker_environment

    env = dict(os.environ, **worker_environment())
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 900  # generous: the first process compiles the kernel (slow on a loaded machine)
    n_done = 0
    while time.time() < deadline and proc.poll() is None:
        if (path / ".zattrs").is_file():
            try:
                n_done = int(CampaignStore.open(path).done().sum())
            except Exception:  # a store being created or written: look again
                n_done = 0
            if n_done >= 4:
                break
        time.sleep(0.02)
    assert proc.poll() is None, "the campaign finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = CampaignStore.open(path)
    assert 4 <= partial.done().sum() < 24
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "already in the store" in res.stdout
    assert_same_store(ref, path)
    assert not list(path.rglob("*.partial"))


def test_two_worker_local_cluster_and_resume_of_a_finished_store(reference, tmp_path):
    path = tmp_path / "dask"
    summary = run_campaign(small(), path, workers=2, progress=False)
    assert summary.chunks_computed == 3
    assert_same_store(reference, path)
    again = run_campaign(small(), path, workers=2, progress=False)
    assert again.chunks_computed == 0 and again.chunks_skipped == 3
    with pytest.raises(InputError, match="holds another campaign"):
        run_campaign(small(seed=99), path, workers=0, progress=False)


def test_killed_worker_does_not_fail_the_campaign(reference, tmp_path):
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(n_written):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        path = tmp_path / "killed"
        data = small_data()
        data["campaign"]["chunk_size"] = 2  # five chunks: some are still to run when the worker dies
        c = campaign_from_dict(data, base_dir=SMALL.parent, source=str(SMALL))
        summary = run_campaign(c, path, scheduler=cluster.scheduler_address, progress=False, on_chunk=kill_one)
        assert killed and summary.chunks_computed == 5
    ref, got = store_arrays(reference), store_arrays(path)
    for name in ref:
        assert same(ref[name], got[name]), name


def test_report(reference, tmp_path):
    import pandas as pd

    from rlvsim.analysis.campaign_report import wilson_interval, write_campaign_report

    paths = write_campaign_report(reference, tmp_path)
    for key in ("summary", "success", "worst_runs", "envelopes", "report", "envelopes_png", "histograms_png"):
        assert paths[key].is_file(), key
    ds = CampaignStore.open(reference).dataset().load()
    success = pd.read_csv(paths["success"])
    k = int((ds["success"].values == 1).sum())
    assert success.loc[0, "successes"] == k and success.loc[0, "runs"] == 10
    assert success.loc[0, "success_rate"] == pytest.approx(k / 10)
    lo, hi = wilson_interval(k, 10)
    assert success.loc[0, "success_rate_low95"] == pytest.approx(lo)
    summary = pd.read_csv(paths["summary"])
    row = summary[(summary.metric == "max_abs_error_deg") & (summary.component == "pitch")].iloc[0]
    pitch = ds["max_abs_error_deg"].values[0, :, 1]
    assert row["max"] == pytest.approx(pitch.max()) and row["p50"] == pytest.approx(np.median(pitch))
    env = pd.read_csv(paths["envelopes"])
    e = env[(env.variable == "error") & (env.component == "pitch")]
    np.testing.assert_allclose(e["max"].to_numpy(), np.nanmax(np.abs(ds["error_deg"].values[0, :, :, 1]), axis=0))
    worst = pd.read_csv(paths["worst_runs"])
    assert worst.loc[0, "worst_max_abs_error_deg"] == pytest.approx(np.nanmax(ds["max_abs_error_deg"].values))
    assert "vehicle.aero.Cm_alpha [percent]" in worst.columns
    html = paths["report"].read_text()
    assert "Success rate" in html and "data:image/png;base64," in html
    # the same data as the wilson interval of the textbook case 8/10
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)


def test_diverging_runs_are_stored_with_status_and_time(tmp_path):
    """A run that diverges ends with its status and failure time; it does not stop the batch."""
    from rlvsim.analysis.campaign_report import write_campaign_report
    from rlvsim.sim.status import Status

    data = small_data()
    data["campaign"].update(runs=4, chunk_size=4)
    # the pitch disturbance's amplitude +-1e12 deg/s^2: the small campaign's own dispersion (the
    # same compiled kernel as ``reference``), widened so that every run diverges
    pitch = data["dispersion"][4]
    assert pitch["target"] == "disturbance.amplitude.pitch" and pitch["distribution"] == "uniform"
    pitch.update(low=-1e12, high=1e12)
    c = campaign_from_dict(data, base_dir=SMALL.parent, source=str(SMALL))
    run_campaign(c, tmp_path / "s", workers=0, progress=False)
    ds = CampaignStore.open(tmp_path / "s").dataset().load()
    status = ds["status"].values[0]
    assert np.all(status > 0) and len(set(status)) == 1, status  # each failed, the same way
    name = Status(int(status[0])).name
    t_fail = ds["t_fail_s"].values[0]
    assert np.all((t_fail > 0) & (t_fail < 0.6))
    assert np.all(ds["success"].values[0] == 0) and np.all(ds["done"].values[0] == 1)
    paths = write_campaign_report(tmp_path / "s", tmp_path / "r")
    import pandas as pd

    success = pd.read_csv(paths["success"])
    assert success.loc[0, name.lower()] == 4 and success.loc[0, "successes"] == 0
    worst = pd.read_csv(paths["worst_runs"])
    assert list(worst["status"]) == [name] * 4
    assert worst["t_fail_s"].is_monotonic_increasing


def test_a_baseline_controller_flies_a_campaign(tmp_path):
    """Campaigns accept any registered controller: LQR beside CAFHC, one store."""
    summary = run_campaign(small(controllers=["cafhc", "lqr"], runs=4), tmp_path / "s", workers=0, progress=False)
    assert summary.chunks_computed == 2
    store = CampaignStore.open(tmp_path / "s")
    assert list(store.controllers) == ["cafhc", "lqr"]
    status = np.asarray(store.group["status"][...])
    assert status.shape[0] == 2 and np.all(status == 0)  # both controllers completed every run
    err = np.asarray(store.group["max_abs_error_deg"][...])  # (controller, run, channel)
    assert np.all(np.isfinite(err)) and not np.array_equal(err[0], err[1])  # two different controllers flew

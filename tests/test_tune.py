"""Gain tuning: tunable fields and their coordinates, the costs' metrics against the
workbench's, the controller's build traced in the tuned values, and the gradient of a
whole flight's cost against central differences."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rlvsim
from rlvsim.analysis import standard_metrics as sm
from rlvsim.control.registry import resolve
from rlvsim.control.tunable import (
    Tunable,
    build_traced,
    controller_tunables,
    section_table,
    tunable_fields,
    with_values,
)
from rlvsim.scenario import load_scenario
from rlvsim.sim.closed_loop import run
from rlvsim.sim.prepare import controller_section, design_context, prepare
from rlvsim.tune import costs
from rlvsim.tune.problem import TuningProblem, record_times

TUNABLE = ("cafhc", "afhc", "pid", "ndi", "smc", "backstepping", "lqr")


# --------------------------------------------------------------------------- coordinates
@pytest.mark.parametrize("scale", ["log", "linear"])
def test_every_coordinate_lands_inside_the_bounds_and_maps_back(scale):
    t = Tunable(0.5, 30.0, scale)
    z = np.linspace(-20.0, 20.0, 81)
    v = np.asarray(t.from_coordinate(jnp.asarray(z)))
    assert np.all(v > 0.5) and np.all(v < 30.0) and np.all(np.diff(v) > 0)
    # the logit's slope 1/(u (1 - u)) ~ e^|z| magnifies the rounding of u near the bounds
    assert np.all(np.abs(t.to_coordinate(v) - z) <= 1e-14 * (1.0 + np.exp(np.abs(z))))
    mid = float(t.from_coordinate(0.0))
    assert mid == pytest.approx(np.sqrt(0.5 * 30.0) if scale == "log" else 15.25, rel=1e-12)
    with pytest.raises(ValueError, match="strictly inside"):
        t.to_coordinate(30.0)


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="lower < upper"):
        Tunable(2.0, 1.0)
    with pytest.raises(ValueError, match="positive lower bound"):
        Tunable(0.0, 1.0, "log")
    with pytest.raises(ValueError, match="allowed: log, linear"):
        Tunable(0.1, 1.0, "cubic")


@pytest.mark.parametrize("name", TUNABLE)
def test_every_shipped_value_of_a_tunable_field_is_inside_its_bounds(name):
    cls = resolve(name)
    fields = controller_tunables(cls)
    assert fields, name
    section = controller_section(load_scenario("case2"), cls)  # CAFHC's Rx, R0 have no default
    for f in fields:
        z = np.atleast_1d(f.tunable.to_coordinate(getattr(section, f.name)))
        assert z.size == (f.size or 1) and np.all(np.isfinite(z)), f.name


def test_the_docs_table_lists_every_tunable_field():
    """docs/tuning.md's table of tunable fields and scales is the controllers' declarations."""
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "tuning.md").read_text()
    rows = {
        m[1]: (re.findall(r"`(\w+)`", m[2]), m[3]) for m in re.finditer(r"^\| `(\w+)` \| (.*) \| (\w+) \|$", text, re.M)
    }
    assert set(rows) == set(TUNABLE)
    for name, (names, scale) in rows.items():
        fields = controller_tunables(resolve(name))
        assert names == [f.name for f in fields] and {f.tunable.scale for f in fields} == {scale}, name


def test_a_section_table_reads_back_as_the_same_section():
    cls = resolve("smc")
    section = cls.Parameters()
    again = cls.Parameters.model_validate(section_table(section))
    assert again == section


# --------------------------------------------------------------------------- the costs' metrics
@pytest.fixture(scope="module")
def pid_run():
    """A 1-s case-2 PID run: its dataset (deg) and its records (SI)."""
    sc = load_scenario("case2").with_duration(1.0)
    loop = prepare(sc, "pid")
    return rlvsim.simulate(sc, "pid").dataset, loop, run(loop)


@pytest.mark.parametrize("t_start", [0.3, 0.315, 0.0])
def test_the_costs_metrics_are_the_workbench_metrics(pid_run, t_start):
    """ISE, ITAE, effort and total variation of the JAX costs equal the NumPy functions of
    rlvsim.analysis.standard_metrics on the same run, per channel summed, for a window that
    starts on a record (0.3 s), between two (0.315 s: interpolated) and at the start."""
    ds, loop, rec = pid_run
    t = ds["time"].values
    np.testing.assert_allclose(record_times(loop), t, rtol=0, atol=1e-12)
    e, u = ds["error"].values, ds["deflection_command"].values
    win = costs.Window.of(t, t_start)
    expected = {
        "ise": sum(sm.ise(t, e[:, k], t_start) for k in range(3)),
        "itae": sum(sm.itae(t, e[:, k], t_start) for k in range(3)),
        "effort": sum(sm.control_effort(t, u[:, k], t_start) for k in range(3)),
        "total_variation": sum(sm.total_variation(t, u[:, k], t_start) for k in range(3)),
    }
    got = {
        "ise": costs.ise(win, e),
        "itae": costs.itae(win, e),
        "effort": costs.effort(win, u),
        "total_variation": costs.total_variation(win, u),
    }
    for k, v in expected.items():
        assert v > 0 and float(got[k]) == pytest.approx(v, rel=1e-12), k
    # and from the records in SI, as the tuning cost takes them
    act = loop.plant.vehicle.actuators
    terms = costs.run_terms(
        win, rec.info["error"], rec.plant_input.deflection_command, act.position_limit, act.rate_limit
    )
    for k, v in expected.items():
        assert float(terms[k]) == pytest.approx(v, rel=1e-9), k


def test_the_penalties_are_zero_inside_the_limits_and_grow_outside():
    t = np.linspace(0.0, 1.0, 11)
    win = costs.Window.of(t)
    u = np.zeros((11, 3))
    u[3:6, 1] = 12.0  # deg: 2 deg beyond a 10-deg limit for three held samples, 0.1 s each
    assert float(costs.limit_excess(win, u, [10.0, 10.0, 10.0])) == pytest.approx(3 * 0.1 * 4.0, rel=1e-12)
    assert float(costs.limit_excess(win, u, [20.0, 20.0, 20.0])) == 0.0
    # the jumps of 12 deg in 0.1 s are 120 deg/s: 20 beyond a 100-deg/s limit, twice
    assert float(costs.rate_excess(win, u, [100.0] * 3)) == pytest.approx(2 * 0.1 * 400.0, rel=1e-12)
    assert float(costs.rate_excess(win, u, [200.0] * 3)) == 0.0


def test_cost_weights_name_what_is_allowed():
    with pytest.raises(ValueError, match="allowed: ise, itae"):
        costs.CostWeights.of({"iae": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        costs.CostWeights.of({"ise": -1.0})


# --------------------------------------------------------------------------- the build, traced
def test_the_traced_lyapunov_solution_is_scipys():
    """CAFHC's P B of eq. (26) in the Lyapunov form (r = 2 rho^2), closed form in JAX, against
    SciPy's ``solve_continuous_lyapunov`` through ``solve_tracking_riccati``."""
    from rlvsim.control.riccati import error_dynamics, lyapunov_PB, solve_tracking_riccati

    for k1, k2, q in [(5.0, 40.0, (1.0, 1.0)), (0.7, 300.0, (3.0, 0.02)), (40.0, 2.0, (1e-3, 50.0))]:
        A, B = error_dynamics(k1, k2)
        sol = solve_tracking_riccati(A, B, np.diag(q), 0.2, 2 * 0.2**2)
        assert sol.kind == "lyapunov"
        PB = np.asarray(lyapunov_PB(k1, k2, q))
        # SciPy's Bartels-Stewart solution carries its own rounding (1e-12 relative on p12 of
        # the third case, which the closed form gives exactly: q1 / (2 k2) = 2.5e-4)
        np.testing.assert_allclose(PB, (sol.P @ B)[:, 0], rtol=1e-11)
        p12, p22 = PB
        P = np.array([[k2 * p22 + k1 * p12, p12], [p12, p22]])
        residual = A.T @ P + P @ A + np.diag(q)
        assert np.max(np.abs(residual)) <= 1e-14 * np.max(np.abs(P @ A))


def test_tuning_cafhcs_riccati_gains_needs_the_papers_r():
    from rlvsim.config import InputError
    from rlvsim.control.cafhc import gains_of

    section = controller_section(load_scenario("case2"), resolve("cafhc"))
    given_r = section.model_copy(update={"r": (0.08, 0.08, 0.08)})
    with pytest.raises(InputError, match="cafhc.r: tuning k1, k2, rho or Q_diagonal needs r left out"):
        jax.jit(lambda k1: gains_of(with_values(given_r, {"k1": k1})).PB)(jnp.asarray(section.k1))


def test_the_differentiable_care_is_python_controls_lqr_and_its_derivative_the_difference():
    """``riccati.care``: the value against python-control's ``lqr`` on a random 6-state,
    3-input system of the LQR's structure; the derivative of the gain's norm along a
    scaling of the weights (reverse mode, through the implicit Lyapunov rule) against a
    central difference."""
    import control

    from rlvsim.control.riccati import care

    rng = np.random.default_rng(1)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [rng.normal(size=(3, 3)), rng.normal(size=(3, 3))]])
    B = np.vstack([np.zeros((3, 3)), rng.normal(size=(3, 3))])
    Q, R = np.diag(rng.uniform(1, 5, 6)), np.diag(rng.uniform(1, 3, 3))
    K, S, _ = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(np.asarray(care(A, B, Q, R)), S, rtol=1e-12, atol=1e-12 * np.abs(S).max())

    def gain(s):
        return jnp.sum(jnp.linalg.solve(R * s, B.T @ care(A, B, Q * s**2, R * s)) ** 2)

    h = 1e-5
    fd = (gain(1.3 + h) - gain(1.3 - h)) / (2 * h)
    assert float(jax.jit(jax.grad(gain))(1.3)) == pytest.approx(float(fd), rel=1e-8)


@pytest.mark.parametrize("name", TUNABLE)
def test_a_build_traced_in_the_tuned_values_gives_the_shipped_numbers(name):
    sc = load_scenario("case2").with_duration(0.1)
    cls = resolve(name)
    section = controller_section(sc, cls)
    ctx = design_context(sc, 1.0 / sc.spec.controller.sample_rate)
    _, eager = cls.build(section, ctx)
    values = {f.name: jnp.asarray(getattr(section, f.name), dtype=float) for f in tunable_fields(cls.Parameters)}
    traced = jax.jit(lambda v: build_traced(cls, section, v, ctx))(values)
    # CAFHC's P B: the closed form traced, SciPy's solver on the host (to rounding)
    # LQR's K: the CARE by SciPy traced, by python-control (SLICOT) on the host
    rtol = {"cafhc": 1e-13, "afhc": 1e-13, "lqr": 1e-10}.get(name, 1e-15)
    for a, b in zip(jax.tree_util.tree_leaves(traced), jax.tree_util.tree_leaves(eager), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=0)


def test_a_start_outside_the_bounds_is_refused_naming_the_field():
    from rlvsim.config import InputError

    sc = load_scenario("case2").with_duration(0.1)
    with pytest.raises(InputError, match=r"controllers\.pid\.damping: .* strictly between 0.2 and 3"):
        TuningProblem([sc], "pid", parameters={"damping": {"value": [0.7, 0.7, 5.0], "unit": "1"}}).initial()


def test_an_unknown_tunable_parameter_is_refused_with_the_allowed_ones():
    from rlvsim.config import InputError

    with pytest.raises(InputError, match="allowed: natural_frequency, damping, integral_pole"):
        TuningProblem([load_scenario("case2").with_duration(0.1)], "pid", params=["Kp"])


# --------------------------------------------------------------------------- the gradient
@pytest.mark.slow
@pytest.mark.parametrize("name", ["pid", "lqr"])
def test_the_gradient_of_a_whole_flight_matches_central_differences(name):
    """The reverse-mode gradient of the 25-s case2_mismatch cost (ISE and the penalties,
    from 2 s), along a random direction of every tunable component, against a central
    difference of the cost."""
    problem = TuningProblem(["case2_mismatch"], name, metrics_start=2.0, gradient="reverse")
    assert problem.cases[0].loop.checkpoint
    z0 = jnp.asarray(problem.initial())
    cost = jax.jit(problem.cost)
    value, grad = jax.jit(problem.value_and_grad)(z0)
    direction = np.random.default_rng(7).standard_normal(z0.size)
    direction /= np.linalg.norm(direction)
    h = 1e-4
    fd = (cost(z0 + h * direction) - cost(z0 - h * direction)) / (2 * h)
    assert np.isfinite(value) and float(value) == pytest.approx(float(cost(z0)), rel=1e-12)
    assert float(jnp.dot(grad, direction)) == pytest.approx(float(fd), rel=1e-5)


def test_auto_differentiates_forward_up_to_16_coordinates_and_in_reverse_above():
    """``gradient="auto"``: forward mode (no checkpoints) for PID's 9 coordinates, reverse
    mode through the checkpointed loop for CAFHC's 30; ``forward`` and ``reverse`` force it."""
    from rlvsim.tune.problem import FORWARD_UP_TO

    sc = load_scenario("case2_mismatch").with_duration(0.1)
    for name, n, expected in (("pid", 9, "forward"), ("cafhc", 30, "reverse")):
        problem = TuningProblem([sc], name)
        assert (sum(problem.sizes), problem.gradient) == (n, expected)
        assert problem.cases[0].loop.checkpoint == (expected == "reverse")
    assert 9 <= FORWARD_UP_TO < 30
    assert TuningProblem([sc], "cafhc", gradient="forward").gradient == "forward"
    from rlvsim.config import InputError

    with pytest.raises(InputError, match="allowed: auto, forward, reverse"):
        TuningProblem([sc], "pid", gradient="adjoint")


# --------------------------------------------------------------------------- dispersed runs
DISPERSION = [
    {
        "target": "vehicle.aero.Cm_alpha",
        "mode": "relative",
        "distribution": "uniform",
        "low": -30.0,
        "high": 30.0,
        "unit": "percent",
    },
    {
        "target": "atmosphere.density_scale",
        "mode": "offset",
        "distribution": "uniform",
        "low": -0.1,
        "high": 0.1,
        "unit": "1",
    },
]


@pytest.fixture(scope="module")
def dispersed():
    sc = load_scenario("case2_mismatch").with_duration(1.0)
    return TuningProblem([sc], "pid", metrics_start=0.5, dispersion=DISPERSION, runs=4, reduction="softmax")


def test_dispersed_runs_are_the_campaigns_runs_and_held_out_runs_are_others(dispersed):
    """Run k of a dispersed problem flies campaign run ``first_run + k``: its ISE equals the
    workbench's ISE of that run flown by the campaign kernel; a problem from run 4 on draws
    other numbers (held out), the same as the campaign's runs 4-7."""
    from rlvsim.campaign.draws import draws_si
    from rlvsim.campaign.kernel import CampaignKernel

    case = dispersed.cases[0]
    z0 = jnp.asarray(dispersed.initial())
    ise_runs = np.asarray(dispersed.case_terms(z0)[0]["ise"])
    kernel = CampaignKernel(case.campaign, "pid")
    out = kernel(case.draws, case.run_indices)
    t = out["t"]
    for k in range(4):
        e = np.degrees(out["error"][k])
        expected = sum(sm.ise(t, e[:, j], 0.5) for j in range(3))
        assert ise_runs[k] == pytest.approx(expected, rel=1e-9), k
    assert len(set(np.round(ise_runs, 12))) == 4  # the draws act
    held = TuningProblem(
        [load_scenario("case2_mismatch").with_duration(1.0)], "pid", dispersion=DISPERSION, runs=4, first_run=4
    )
    np.testing.assert_array_equal(held.cases[0].draws, draws_si(case.campaign, np.arange(4, 8)))
    assert not np.any(np.isin(held.cases[0].draws, case.draws))


def test_the_soft_maximum_over_runs_lies_between_the_mean_and_the_worst_and_its_gradient_is_exact(dispersed):
    z0 = jnp.asarray(dispersed.initial())
    c = np.asarray(dispersed.run_costs(z0)[0])
    soft = float(dispersed.cost(z0))
    assert c.mean() < soft < c.max()
    value, grad = jax.jit(jax.value_and_grad(dispersed.cost))(z0)
    d = np.random.default_rng(3).standard_normal(z0.size)
    d /= np.linalg.norm(d)
    cost = jax.jit(dispersed.cost)
    h = 1e-4
    fd = (cost(z0 + h * d) - cost(z0 - h * d)) / (2 * h)
    assert float(value) == pytest.approx(soft, rel=1e-12)
    assert float(jnp.dot(grad, d)) == pytest.approx(float(fd), rel=1e-6)


# --------------------------------------------------------------------------- the methods
@pytest.fixture(scope="module")
def small():
    """A 0.2-s case2_mismatch PID problem: the methods' test bench (compiled once)."""
    return TuningProblem([load_scenario("case2_mismatch").with_duration(0.2)], "pid")


@pytest.mark.parametrize("method", ["adam", "lbfgs", "slsqp", "nelder-mead"])
def test_every_method_keeps_to_its_budget_and_never_loses_its_best(small, method):
    from rlvsim.tune.methods import GRADIENT_METHODS, minimise

    state = minimise(small, method, 8)
    h = state.history
    # the budget is never exceeded; a method stopped short of it must have converged, and
    # Adam (no stopping rule) spends it exactly, stopped by it, not done
    assert len(h) <= 8
    if method == "adam":
        assert len(h) == 8 and not state.done
    else:
        assert len(h) == 8 or state.done, (len(h), state.done)
    best = [r["best_cost"] for r in h]
    assert best == sorted(best, reverse=True) and state.best_cost == best[-1] <= h[0]["cost"]
    assert state.best_cost == pytest.approx(float(small.compiled[0](jnp.asarray(state.best_z))), rel=1e-12)
    gradients = sum(r["gradient"] for r in h)
    assert gradients == (len(h) if method == "adam" else gradients) and (gradients > 0) == (method in GRADIENT_METHODS)
    assert all(b["wall_s"] >= a["wall_s"] for a, b in zip(h, h[1:], strict=False))


def test_a_method_resumed_from_its_saved_state_goes_on_as_if_never_stopped(small, tmp_path):
    """Adam stopped after 3 simulations, its state saved and loaded (as after a kill), and
    run on to 6, gives the costs of an uninterrupted run of 6."""
    from rlvsim.tune.methods import State, minimise

    whole = minimise(small, "adam", 6)
    part = minimise(small, "adam", 3)
    part.save(tmp_path / "state.json")
    resumed = minimise(small, "adam", 6, state=State.load(tmp_path / "state.json"))
    assert [r["cost"] for r in resumed.history] == [r["cost"] for r in whole.history]
    assert resumed.best_z == whole.best_z


def test_forward_and_reverse_mode_give_one_gradient(small):
    """The methods' 0.2-s PID problem differentiates in forward mode (9 coordinates); the
    reverse-mode gradient of the same cost agrees with it to rounding."""
    assert small.gradient == "forward"
    z0 = jnp.asarray(small.initial())
    value, forward = small.compiled[1](z0)
    reverse = jax.jit(jax.grad(small.cost))(z0)
    assert float(value) == pytest.approx(float(small.compiled[0](z0)), rel=1e-12)
    assert np.all(np.isfinite(forward)) and np.count_nonzero(forward) == forward.size
    np.testing.assert_allclose(forward, reverse, rtol=1e-9, atol=1e-12 * float(np.max(np.abs(reverse))))


def test_forward_mode_through_cafhc_is_finite_and_matches_central_differences():
    """CAFHC's law takes norms of vectors that are zero at the start (its fuzzy parameters;
    the tracking error at the trim point). With ``jnp.sqrt`` there, forward mode is NaN in
    every component (0 times an infinite derivative); ``linalg3.norm`` gives 0 there."""
    problem = TuningProblem(
        [load_scenario("case2_mismatch").with_duration(0.02)], "cafhc", gradient="forward", metrics_start=0.0
    )
    z0 = jnp.asarray(problem.initial())
    _, grad = problem.compiled[1](z0)
    assert np.all(np.isfinite(grad)), grad
    d = np.random.default_rng(5).standard_normal(z0.size)
    d /= np.linalg.norm(d)
    h = 1e-4
    cost = problem.compiled[0]
    fd = (cost(z0 + h * d) - cost(z0 - h * d)) / (2 * h)
    assert float(jnp.dot(grad, d)) == pytest.approx(float(fd), rel=1e-5)


def test_an_unknown_method_is_refused_with_the_allowed_ones(small):
    from rlvsim.tune.methods import minimise

    with pytest.raises(ValueError, match="allowed: adam, lbfgs, slsqp, nelder-mead"):
        minimise(small, "bfgs", 3)


# --------------------------------------------------------------------------- rlvsim tune
def _short_scenario(tmp_path, seconds: float = 0.5):
    """case2_mismatch cut to ``seconds``, as a file (the command takes paths)."""
    import sys as _sys

    from rlvsim.config import load_toml
    from rlvsim.scenario import resolve_scenario_path

    _sys.path.insert(0, str(pathlib_root()))
    from tests.toml_writer import dumps

    src = resolve_scenario_path("case2_mismatch")
    data = load_toml(src)
    data["simulation"]["duration"] = {"value": seconds, "unit": "s"}
    vehicle = data["scenario"]["vehicle"]
    if vehicle.endswith(".toml"):
        data["scenario"]["vehicle"] = str((src.parent / vehicle).resolve())
    path = tmp_path / "short.toml"
    path.write_text(dumps(data))
    return path


def pathlib_root():
    import pathlib

    return pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_rlvsim_tune_writes_the_tuned_section_that_compare_reproduces_and_resumes(tmp_path, wide_console):
    """The command on a 0.5-s case2_mismatch (PID, 2 tuning runs, 2 held-out runs, a budget of
    3 simulations per method) writes every file; the tuned section, given to ``rlvsim
    compare``, reproduces the command's nominal metrics; the same command again resumes:
    every method is at its budget, nothing is flown again, the section is the same."""
    import json

    import pandas as pd
    from typer.testing import CliRunner

    from rlvsim.cli import app

    sc = _short_scenario(tmp_path)
    out = tmp_path / "tuned"
    args = ["tune", str(sc), "-c", "pid", "--runs", "2", "--heldout", "2", "--iterations", "3"]
    args += ["--t-start", "0.2", "--out", str(out)]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    for f in (
        "pid.toml",
        "convergence.csv",
        "convergence.png",
        "heldout.csv",
        "heldout.md",
        "nominal.csv",
        "tune.json",
        "timing.json",
    ):
        assert (out / f).is_file(), f
    timing = json.loads((out / "timing.json").read_text())
    assert (timing["gradient_mode"], timing["coordinates"]) == ("forward", 9)
    assert timing["gradient_first_call_s"] > 0 and timing["cost_first_call_s"] > 0
    conv = pd.read_csv(out / "convergence.csv")
    assert set(conv["method"]) == {"adam", "lbfgs", "slsqp", "nelder-mead"}
    assert conv.groupby("method")["simulation"].max().max() <= 3
    held = pd.read_csv(out / "heldout.csv")
    assert set(held["run"]) == {2, 3}  # runs tuning never saw
    assert set(held["gains"]) == {"shipped", "tuned", "best of lbfgs", "best of slsqp", "best of nelder-mead"}
    section_text = (out / "pid.toml").read_text()
    assert "rlvsim tune" in section_text and 'unit = "rad/s"' in section_text
    cmp_out = tmp_path / "cmp"
    again = CliRunner().invoke(
        app,
        [
            "compare",
            str(sc),
            "--controllers",
            "pid,pid@tuned",
            "--controller-params",
            f"pid@tuned={out / 'pid.toml'}",
            "--t-start",
            "0.2",
            "--out",
            str(cmp_out),
        ],
    )
    assert again.exit_code == 0, again.output
    from rlvsim.analysis.compare import read_metrics

    nominal, compared = read_metrics(out / "nominal.csv"), read_metrics(cmp_out / "metrics.csv")
    tuned = compared[compared["controller"] == "pid@tuned"].reset_index(drop=True)
    shipped = compared[compared["controller"] == "pid"].reset_index(drop=True)
    assert len(tuned) == len(shipped) == len(nominal) == 3
    for col in ("ise", "iae", "max_abs_error", "total_variation"):
        np.testing.assert_allclose(tuned[col], nominal[col], rtol=1e-12, err_msg=col)
    assert not np.allclose(shipped["ise"], tuned["ise"])  # beside it, the shipped gains
    resumed = CliRunner().invoke(app, args)
    assert resumed.exit_code == 0, resumed.output
    assert pd.read_csv(out / "convergence.csv").equals(conv)
    assert (out / "pid.toml").read_text().splitlines()[2:] == section_text.splitlines()[2:]
    judged = CliRunner().invoke(app, [*args, "--heldout-first", "4"])  # the same tuning judged on runs 4, 5
    assert judged.exit_code == 0, judged.output
    assert pd.read_csv(out / "convergence.csv").equals(conv)  # nothing tuned again
    assert set(pd.read_csv(out / "heldout.csv")["run"]) == {4, 5}
    refused = CliRunner().invoke(app, [*args, "--heldout-first", "1"])  # a run that tuning flew
    assert refused.exit_code == 2 and "--heldout-first" in refused.output
    changed = [*args[:9], "4", *args[10:]]  # --iterations 4: another configuration in the same folder
    assert changed[8] == "--iterations"
    other = CliRunner().invoke(app, changed)
    assert other.exit_code == 2 and "iterations" in other.output and "another --out" in other.output

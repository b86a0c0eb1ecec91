"""The control-oriented attitude model (eq. 8-15, 20) against the simulator itself."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rlvsim._pytree import replace
from rlvsim.dynamics.attitude_model import (
    attitude_model,
    euler_acceleration_terms,
    paper_coefficients,
)
from rlvsim.dynamics.initial import initial_state
from rlvsim.dynamics.rigid_body import evaluate, plant_input
from rlvsim.dynamics.rotations import euler_kinematics_matrix
from rlvsim.scenario import load_scenario
from rlvsim.vehicle.model import MassProperties, inertia_tensor

DEG = np.pi / 180.0
SCENARIO = load_scenario("rlv_doublet")
PARAMS = SCENARIO.plant_params()
VEHICLE = SCENARIO.vehicle


# every aerodynamic moment derivative non-zero (the paper's RLV has Cl_p = Cn_r = 0) and a large Jxz
_AERO_ALL = replace(
    VEHICLE.aero,
    Cl_beta=-0.05,
    Cl_p=-0.3,
    Cn_r=-0.4,
    Cm_beta=0.02,
    Cl_r=0.1,
    Cn_p=-0.05,
    Cn_beta=0.08,
    CL_beta=0.1,
    CY_da=0.01,
)
VEHICLE_ALL = replace(
    VEHICLE,
    aero=_AERO_ALL,
    mass=MassProperties(mass=7500.0, inertia=jnp.asarray(inertia_tensor(885.0, 8110.0, 7770.0, Jxz=300.0))),
)
PARAMS_ALL = replace(PARAMS, vehicle=VEHICLE_ALL)


@jax.jit
def _model_and_truth_p(x, params):
    """(f, g, u, simulator's Euler accelerations) at state x with the aero deflection = u."""
    u = plant_input(deflection_command=x.deflection)
    t = 0.0
    xdot, out = evaluate(t, x, u, params)
    # d/dt of the simulator's Euler rates along the state derivative
    _, euler_acc = jax.jvp(lambda s: evaluate(t, s, u, params)[1].euler_rates, (x,), (xdot,))
    f, g = attitude_model(params.vehicle, out)
    return f, g, x.deflection, euler_acc


def _model_and_truth(x, params=PARAMS):
    return _model_and_truth_p(x, params)


def _state(
    roll=0.0,
    pitch=15.0,
    yaw=0.0,
    alpha=15.0,
    beta=0.0,
    rates=(0.0, 0.0, 0.0),
    defl=(0.0, -1.505, 0.0),
    altitude=30e3,
    mach=8.0,
):
    i = SCENARIO.spec.initial
    return initial_state(
        SCENARIO.earth(),
        SCENARIO.wind(),
        latitude=i.latitude,
        longitude=i.longitude,
        altitude=altitude,
        roll=roll * DEG,
        pitch=pitch * DEG,
        yaw=yaw * DEG,
        mach=mach,
        alpha=alpha * DEG,
        beta=beta * DEG,
        body_rates=tuple(r * DEG for r in rates),
        deflection=tuple(d * DEG for d in defl),
    )


STATES = {
    "doublet_initial": SCENARIO.initial_state(),
    "rates": _state(rates=(20.0, -10.0, 15.0)),
    "attitude": _state(
        roll=30.0, pitch=40.0, yaw=-120.0, alpha=22.0, beta=4.0, rates=(-15.0, 8.0, 25.0), defl=(5.0, -12.0, 7.0)
    ),
    "case1_like": _state(
        roll=-8.0,
        pitch=25.0,
        yaw=10.0,
        alpha=25.0,
        beta=-3.0,
        rates=(40.0, 30.0, -35.0),
        defl=(-15.0, 18.0, -9.0),
        altitude=50e3,
        mach=15.0,
    ),
    "steep": _state(
        roll=120.0, pitch=-70.0, yaw=170.0, alpha=-5.0, beta=8.0, rates=(5.0, -50.0, 10.0), defl=(19.0, 3.0, -19.0)
    ),
}


@pytest.mark.parametrize("vehicle", ["rlv_mao2019", "all_derivatives"])
@pytest.mark.parametrize("name", list(STATES))
def test_model_equals_simulator_euler_accelerations(name, vehicle):
    params = PARAMS if vehicle == "rlv_mao2019" else PARAMS_ALL
    f, g, u, truth = (np.asarray(a) for a in _model_and_truth(STATES[name], params))
    model = f + g @ u
    # round-off is relative to the terms summed (the trimmed doublet state has f = -g u nearly)
    scale = max(np.abs(truth).max(), np.abs(f).max(), np.abs(g @ u).max())
    assert scale > 0.1  # non-trivial accelerations are being compared
    np.testing.assert_allclose(model, truth, rtol=0, atol=1e-10 * scale)
    # neither part is negligible: dropping either breaks the match by far more than the tolerance
    assert np.abs(f - truth).max() > 1e-3 * scale
    assert np.abs(g @ u - truth).max() > 1e-3 * scale


def test_control_matrix_is_the_derivative_in_deflection():
    """g = d(Euler accelerations)/d(deflection) of the simulator (rel 1e-10)."""
    x = STATES["attitude"]

    def acc(d):
        return _model_and_truth(replace(x, deflection=d))[3]

    G_sim = np.asarray(jax.jacfwd(acc)(x.deflection))
    _, g, _, _ = _model_and_truth(x)
    g = np.asarray(g)
    np.testing.assert_allclose(g, G_sim, rtol=0, atol=1e-10 * np.abs(G_sim).max())
    # pitch channel: qbar S c Cm_de / Jyy scaled by L; of the paper's order (NOTES item 7: 0.287/deg at case 2)
    assert abs(g[1, 1]) > 1.0


def test_paper_coefficients_match_rigid_body_rotation():
    rng = np.random.default_rng(1)
    c = paper_coefficients(VEHICLE.mass)
    # the paper's a = Jxx Jzz - Jxz^2 with Table 1
    assert c["a"] == pytest.approx(885.0 * 7770.0 - 17.4**2, rel=1e-14)
    for J in (np.asarray(VEHICLE.mass.inertia), inertia_tensor(1200.0, 9000.0, 8500.0, Jxz=450.0)):
        cc = paper_coefficients(MassProperties(mass=1.0, inertia=jnp.asarray(J)))
        for _ in range(5):
            w = rng.normal(size=3)
            M = rng.normal(size=3) * 1e4
            p, q, r = w
            Lb, Mm, N = M
            paper = np.array(
                [
                    (cc["c1"] * r + cc["c2"] * p) * q + cc["c3"] * Lb + cc["c4"] * N,
                    cc["c5"] * p * r - cc["c6"] * (p * p - r * r) + cc["c7"] * Mm,
                    (cc["c8"] * p - cc["c2"] * r) * q + cc["c4"] * Lb + cc["c9"] * N,
                ]
            )
            exact = np.linalg.solve(J, M - np.cross(w, J @ w))
            np.testing.assert_allclose(paper, exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())


def test_paper_coefficients_refuse_jxy():
    J = inertia_tensor(885.0, 8110.0, 7770.0, Jxy=5.0, Jxz=-17.4)
    with pytest.raises(ValueError, match="Jxy = Jyz = 0"):
        paper_coefficients(MassProperties(mass=1.0, inertia=jnp.asarray(J)))


def _eq15_as_printed(phid, thed, psid, theta):
    """The paper's eq. (15), typed from the text."""
    return np.array(
        [
            thed * psid / np.cos(theta) + phid * thed * np.tan(theta),
            -phid * psid * np.cos(theta),
            phid * thed / np.cos(theta) + thed * psid * np.tan(theta),
        ]
    )


@jax.jit
def _ldot_omega_by_jvp(roll, pitch, w):
    rates = euler_kinematics_matrix(roll, pitch) @ w
    _, ld = jax.jvp(lambda a, b: euler_kinematics_matrix(a, b) @ w, (roll, pitch), (rates[0], rates[1]))
    return rates, ld


def test_eq15_as_printed_equals_the_derivative():
    rng = np.random.default_rng(7)
    for _ in range(20):
        roll, pitch = rng.uniform(-np.pi, np.pi), rng.uniform(-1.4, 1.4)
        w = rng.normal(size=3)
        rates, ld = (np.asarray(a) for a in _ldot_omega_by_jvp(roll, pitch, jnp.asarray(w)))
        printed = _eq15_as_printed(*rates, pitch)
        np.testing.assert_allclose(printed, ld, rtol=0, atol=1e-12 * max(1.0, np.abs(ld).max()))
        _, rates_m, ld_m = euler_acceleration_terms(roll, pitch, jnp.asarray(w))
        np.testing.assert_allclose(np.asarray(ld_m), ld, rtol=0, atol=1e-12 * max(1.0, np.abs(ld).max()))
        np.testing.assert_allclose(np.asarray(rates_m), rates, rtol=1e-14, atol=1e-14)
    # with independent (wrong) rates, eq. (15) is not the derivative: the identity uses rates = L omega
    roll, pitch, w = 0.4, 0.6, np.array([0.3, -0.2, 0.5])
    rates, ld = (np.asarray(a) for a in _ldot_omega_by_jvp(roll, pitch, jnp.asarray(w)))
    assert np.abs(_eq15_as_printed(w[0], w[1], w[2], pitch) - ld).max() > 1e-2


def test_the_design_context_model_is_the_attitude_model_compiled_once():
    """``DesignContext.attitude_model`` is ``attitude_model`` as one compiled program (not
    op by op: a table vehicle has hundreds of operations), with the same bits."""
    from rlvsim.control import base
    from rlvsim.sim.prepare import design_context

    ctx = design_context(SCENARIO, 1e-3)
    jax.clear_caches()
    f, g = ctx.attitude_model()
    assert base._attitude_model_compiled._cache_size() == 1
    f_eager, g_eager = attitude_model(ctx.vehicle, ctx.measurement)
    np.testing.assert_array_equal(f, np.asarray(f_eager))
    np.testing.assert_array_equal(g, np.asarray(g_eager))
    f2, _ = ctx.attitude_model(replace(ctx.measurement, roll=ctx.measurement.roll + 0.1))
    assert not np.array_equal(f2, f)

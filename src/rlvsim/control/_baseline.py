"""What the baseline controllers share (docs/baselines.md).

The tracking errors in CAFHC's convention (``e = y_d - x``, ``e' = y_d' - x'``, per
channel roll, pitch, yaw; rad, rad/s); the paper's attitude model at the first
measurement on the *nominal* plant (``DesignContext``); the linearisation of that model
about the initial condition; and the PD gains of a stated natural frequency and damping. Set-up
functions return NumPy arrays; ``tracking_errors`` is pure JAX.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from rlvsim._pytree import replace
from rlvsim.dynamics.attitude_model import attitude_model
from rlvsim.dynamics.rigid_body import evaluate, plant_input
from rlvsim.dynamics.rotations import dcm_from_euler, dcm_from_quaternion, euler_rates_to_body, quaternion_from_dcm

#: the channel axis of the baselines' diagnostics (the dataset's ``channel``: roll, pitch, yaw)
CHANNEL = ("channel",)
#: the surface axis (aileron, elevator, rudder)
SURFACE = ("surface",)


def tracking_errors(meas, ref):
    """``(x, x', e, e')``: attitude, Euler rates, ``e = y_d - x``, ``e' = y_d' - x'`` (rad, rad/s)."""
    x = jnp.stack([meas.roll, meas.pitch, meas.yaw])
    xdot = meas.euler_rates
    return x, xdot, ref.y - x, ref.y_dot - xdot


def pd_gains(natural_frequency, damping) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(Kp, Kd) = (omega^2, 2 zeta omega)`` per channel: ``e'' + Kd e' + Kp e = 0`` has the
    poles ``-zeta omega +- j omega sqrt(1 - zeta^2)``."""
    w, z = jnp.asarray(natural_frequency, dtype=float), jnp.asarray(damping, dtype=float)
    return w * w, 2.0 * z * w  # jnp: traceable in the gains (rlvsim.control.tunable)


def initial_model(ctx):
    """``(meas0, f0 (3,), g0 (3, 3))``: the paper's model ``x'' = f + g u`` of the nominal
    vehicle at the first measurement (rad/s^2, rad/s^2 per rad), from the ``DesignContext``."""
    f0, g0 = ctx.attitude_model()
    return ctx.measurement, f0, g0


def trim_deflection(f0, g0) -> np.ndarray:
    """``u_trim = -g0^-1 f0`` (rad): the deflection that zeroes the model's Euler-angle
    acceleration at the initial condition."""
    return -np.linalg.solve(np.asarray(g0, dtype=float), np.asarray(f0, dtype=float))


@jax.jit
def _acceleration_jacobian(x0, p, vehicle, u, angles0, rates0):
    C_BI0 = dcm_from_quaternion(x0.q_BI)
    C_NI = dcm_from_euler(angles0[0], angles0[1], angles0[2]).T @ C_BI0  # the local frame at t = 0
    omega_offset = x0.omega_BI_B - euler_rates_to_body(angles0[0], angles0[1], rates0)  # Earth, transport rates

    def accel(xi):
        a, r = xi[:3], xi[3:]
        C_BI = dcm_from_euler(a[0], a[1], a[2]) @ C_NI
        state = replace(
            x0, q_BI=quaternion_from_dcm(C_BI), omega_BI_B=euler_rates_to_body(a[0], a[1], r) + omega_offset
        )
        meas = evaluate(0.0, state, plant_input(), p)[1]
        f, g = attitude_model(vehicle, meas)
        return f + g @ u

    xi0 = jnp.concatenate([angles0, rates0])
    return jax.jacfwd(accel)(xi0), accel(xi0)


def linearise(ctx, u_trim: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A21, A22, residual)``: ``d(f + g u)/dx`` and ``d(f + g u)/dx'`` (3x3 each, 1/s^2 and
    1/s) at the initial condition and ``u = u_trim``, by ``jax.jacfwd`` through the plant's
    outputs: the attitude (and the Euler rates) move, the position and the velocity
    relative to the Earth stay, so alpha, beta and the rate terms move with them as in
    flight. ``residual`` is ``f + g u_trim`` there (zero to round-off for the trim).
    ``ctx``: the ``DesignContext`` (its nominal plant and first measurement)."""
    meas0 = ctx.measurement
    angles0 = jnp.stack([meas0.roll, meas0.pitch, meas0.yaw])
    J, res = _acceleration_jacobian(
        ctx.initial_state, ctx.plant, ctx.vehicle, jnp.asarray(u_trim, dtype=float), angles0, meas0.euler_rates
    )
    J = np.asarray(J, dtype=float)
    return J[:, :3], J[:, 3:], np.asarray(res, dtype=float)


def as_array(values) -> jnp.ndarray:
    """``values`` as a float64 array; a tracer (a tuned field, rlvsim.control.tunable) stays one."""
    return jnp.asarray(values, dtype=float)

"""PID on the Euler angles, gains by pole placement on the attitude model, a baseline.

Set-up: the paper's model ``x'' = f + g u`` of the nominal vehicle at the scenario's
initial measurement gives ``b_i = g_ii`` (rad/s^2 per rad); each channel is treated as
the double integrator ``x_i'' = b_i u_i`` (the off-diagonal couplings of ``g`` and the
changes of ``f`` are left to the feedback). Per channel, with ``e = y_d - x`` and the
integrator ``z' = e``,

    u = u_trim + Kp e + Ki z + Kd e'                           (rad)

closes the loop ``s^3 + b Kd s^2 + b Kp s + b Ki = 0``; the gains place its roots at
``(s + p)(s^2 + 2 zeta omega s + omega^2)``:

    Kd = (2 zeta omega + p) / b,  Kp = (omega^2 + 2 zeta omega p) / b,  Ki = p omega^2 / b.

``u_trim = -g^-1 f`` at the initial condition is fed forward (``trim_feedforward``), so
the integrator starts where the model says no deflection change is needed, instead of
winding up to the trim through an error; it then takes up what the model misses.
There is no acceleration feed-forward (a plain PID). Anti-windup, with each surface's
position limit ``L``: the integrator stops (conditional integration) while the
command is beyond the limit and the error would push it further, and ``|Ki z|`` is
clamped at ``L``. The command itself is not clamped (the actuator does that), so a
demand beyond the limit stays visible. docs/baselines.md.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, ClassVar

import jax.numpy as jnp
import numpy as np

from rlvsim._pytree import pytree_dataclass
from rlvsim.config import Strict, quantity_vec
from rlvsim.control._baseline import CHANNEL, SURFACE, as_array, initial_model, tracking_errors, trim_deflection
from rlvsim.control.tunable import Tunable
from rlvsim.dynamics.rigid_body import plant_input


class PidSection(Strict):
    """``[controllers.pid]``. Defaults: the closed-loop poles of ``(s + 4)(s^2 + 5.6 s + 16)``
    per channel: a 4 rad/s, 0.7-damped pair (the bandwidth of the other baselines) and
    the integrator's real pole at 4 rad/s."""

    #: omega of the placed complex pair
    natural_frequency: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3, gt=0), Tunable(0.5, 30.0)] = (
        4.0,
        4.0,
        4.0,
    )
    #: zeta of the placed complex pair
    damping: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, gt=0), Tunable(0.2, 3.0)] = (
        0.7,
        0.7,
        0.7,
    )
    #: p: the placed real pole (the integrator's)
    integral_pole: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3, gt=0), Tunable(0.1, 30.0)] = (
        4.0,
        4.0,
        4.0,
    )
    #: feed the trim deflection -g^-1 f at the initial condition forward
    trim_feedforward: bool = True


@pytree_dataclass
class PidParams:
    Kp: jnp.ndarray  # (3,) rad per rad
    Ki: jnp.ndarray  # (3,) rad per rad s
    Kd: jnp.ndarray  # (3,) rad per rad/s
    u_trim: jnp.ndarray  # (3,) rad
    limit: jnp.ndarray  # (3,) rad, position limits
    dt: float


@pytree_dataclass
class PidState:
    z: jnp.ndarray  # (3,) integral of the error, rad s


def placed_gains(b, natural_frequency, damping, integral_pole) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``(Kp, Ki, Kd)`` placing the roots of ``s^3 + b Kd s^2 + b Kp s + b Ki`` at
    ``-p`` and ``-zeta omega +- j omega sqrt(1 - zeta^2)``, per channel (``jnp``: traceable
    in the placed roots, rlvsim.control.tunable; ``b`` is the model's, checked on the host)."""
    b = np.asarray(b, dtype=float)
    w, z, p = (jnp.asarray(v, dtype=float) for v in (natural_frequency, damping, integral_pole))
    if np.any(np.abs(b) <= 0.0):
        raise ValueError(
            f"pid: the model's control effectiveness diag(g) = {b} has a zero entry at the initial "
            "condition; the channel cannot be placed"
        )
    return (w * w + 2.0 * z * w * p) / b, p * w * w / b, (2.0 * z * w + p) / b


@dataclasses.dataclass(frozen=True)
class PID:
    """Per-channel PID with pole-placed gains, trim feed-forward and anti-windup."""

    name: ClassVar[str] = "pid"
    Parameters: ClassVar[type] = PidSection
    DIAGNOSTICS: ClassVar[dict] = {
        "integral_term": (SURFACE, "rad", "integral term Ki z of each channel's deflection"),
        "integrating": (CHANNEL, "1", "1 where the integrator ran (conditional integration)"),
    }

    @classmethod
    def build(cls, c: PidSection, ctx) -> tuple[PID, PidParams]:
        _, f0, g0 = initial_model(ctx)
        Kp, Ki, Kd = placed_gains(np.diag(g0), c.natural_frequency, c.damping, c.integral_pole)
        u_trim = trim_deflection(f0, g0) if c.trim_feedforward else np.zeros(3)
        return cls(), PidParams(
            Kp=as_array(Kp),
            Ki=as_array(Ki),
            Kd=as_array(Kd),
            u_trim=as_array(u_trim),
            limit=as_array(ctx.position_limit),
            dt=ctx.sample_period,
        )

    def init(self, p: PidParams, meas) -> PidState:
        return PidState(z=jnp.zeros(3))

    def step(self, p: PidParams, st: PidState, t, meas, ref):
        _, _, e, edot = tracking_errors(meas, ref)
        integral = p.Ki * st.z
        u = p.u_trim + p.Kp * e + integral + p.Kd * edot
        # conditional integration: hold z while u is beyond the limit and Ki e pushes it further out
        pushes_out = (jnp.abs(u) >= p.limit) & (jnp.sign(p.Ki * e) == jnp.sign(u))
        integrating = ~pushes_out
        z_max = p.limit / jnp.abs(p.Ki)
        z = jnp.clip(st.z + jnp.where(integrating, p.dt * e, 0.0), -z_max, z_max)
        return (
            PidState(z=z),
            plant_input(deflection_command=u),
            dict(integral_term=integral, integrating=integrating.astype(float)),
        )


CONTROLLER = PID

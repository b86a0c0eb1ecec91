"""LQR on the linearised attitude model, a baseline.

Set-up: the paper's model ``x'' = F(x, x', u) = f + g u`` of the nominal vehicle,
linearised at the scenario's initial condition ``(x0, x0' , u_trim)`` with
``u_trim = -g0^-1 f0`` (``jax.jacfwd`` through the plant's outputs: the attitude and
the Euler rates move, the position and the velocity stay, so alpha and beta move with
the attitude as in flight):

    d/dt [dx; dx'] = A [dx; dx'] + B du,   A = [[0, I], [A21, A22]],   B = [[0], [g0]]

with ``A21 = dF/dx``, ``A22 = dF/dx'`` (3x3 each: the coupled 6-state model) and
``du = u - u_trim``. The gain is python-control's ``control.lqr(A, B, Q, R)`` with
Bryson's rule on the error and on the Euler-angle acceleration that the deflection
demands, ``a = g0 du``:

    Q = diag(1/e_max^2 (3), 1/e'_max^2 (3)),    R = g0^T diag(1/a_max^2) g0

(``du^T R du = sum (a_i / a_max_i)^2``). Weighing the acceleration rather than the
deflection makes the bandwidth a property of the stated targets, not of the surfaces'
effectiveness (which grows fourfold from case 1 to case 2 with the dynamic pressure):
for one channel as a double integrator the poles are those of
``s^2 + sqrt(a^2/e'^2 + 2 a/e) s + a/e`` (a = a_max, e = e_max, e' = e'_max).

The deflection, with ``e = y_d - x``, ``e' = y_d' - x'``:

    u = u_ff + K [e; e']
    u_ff = u_trim + g0^-1 (y_d'' - A21 (y_d - x0) - A22 y_d')

``u_ff`` is the input under which the reference itself is a solution of the linear
model: the trim deflection and the reference's ``y_d''``, and the model's stiffness and
damping along the reference (``A21``, ``A22``). docs/baselines.md.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, ClassVar

import jax.numpy as jnp
import numpy as np

from rlvsim._pytree import is_traced, pytree_dataclass
from rlvsim.config import Strict, quantity_vec
from rlvsim.control._baseline import SURFACE, as_array, initial_model, linearise, tracking_errors, trim_deflection
from rlvsim.control.riccati import care
from rlvsim.control.tunable import Tunable
from rlvsim.dynamics.rigid_body import plant_input
from rlvsim.linalg3 import mv

_DEG = math.pi / 180.0


class LqrSection(Strict):
    """``[controllers.lqr]``: Bryson's rule. Defaults: an attitude error of 1 deg (the
    tracking bound the baselines are held to), a rate error of 4 deg/s and an
    acceleration demand of 16 deg/s^2 weigh alike. On a double integrator they give
    ``s^2 + 6.93 s + 16``: 4 rad/s, damping 0.87 (the bandwidth of the other baselines:
    a_max = omega^2 e_max, e'_max = omega e_max with omega = 4 rad/s)."""

    max_error: Annotated[tuple[float, ...], quantity_vec("angle", 3, gt=0), Tunable(0.05 * _DEG, 20.0 * _DEG)] = (
        1.0 * _DEG,
        1.0 * _DEG,
        1.0 * _DEG,
    )
    max_rate_error: Annotated[
        tuple[float, ...], quantity_vec("angular_rate", 3, gt=0), Tunable(0.2 * _DEG, 80.0 * _DEG)
    ] = (
        4.0 * _DEG,
        4.0 * _DEG,
        4.0 * _DEG,
    )
    max_acceleration: Annotated[
        tuple[float, ...], quantity_vec("angular_acceleration", 3, gt=0), Tunable(0.5 * _DEG, 500.0 * _DEG)
    ] = (
        16.0 * _DEG,
        16.0 * _DEG,
        16.0 * _DEG,
    )


@pytree_dataclass
class LqrParams:
    K: jnp.ndarray  # (3, 6) rad per [rad, rad/s]
    u_trim: jnp.ndarray  # (3,) rad
    g0_inv: jnp.ndarray  # (3, 3) rad per rad/s^2
    A21: jnp.ndarray  # (3, 3) 1/s^2
    A22: jnp.ndarray  # (3, 3) 1/s
    x0: jnp.ndarray  # (3,) rad, the attitude linearised about


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """The set-up's linear model and weights (NumPy), kept for checks and docs."""

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    u_trim: np.ndarray
    x0: np.ndarray


def weights(c: LqrSection, g0) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's ``(Q (6, 6), R (3, 3))`` of the section, with ``R = g0^T diag(1/a_max^2) g0``
    (in ``jnp`` where a tuned weight is traced, rlvsim.control.tunable)."""
    xp: Any = jnp if is_traced(c.max_error, c.max_rate_error, c.max_acceleration) else np
    Q = xp.diag(xp.concatenate([1.0 / xp.asarray(c.max_error) ** 2, 1.0 / xp.asarray(c.max_rate_error) ** 2]))
    g0 = np.asarray(g0, dtype=float)
    R = g0.T @ xp.diag(1.0 / xp.asarray(c.max_acceleration) ** 2) @ g0
    return Q, 0.5 * (R + R.T)


def design(c: LqrSection, ctx) -> LinearModel:
    """Linearise at the initial condition and solve the LQR (python-control)."""
    import control

    meas0, f0, g0 = initial_model(ctx)
    u_trim = trim_deflection(f0, g0)
    A21, A22, _ = linearise(ctx, u_trim)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [A21, A22]])
    B = np.vstack([np.zeros((3, 3)), g0])
    Q, R = weights(c, g0)
    if is_traced(Q, R):  # tuned weights: the CARE solved so that K is differentiable in them
        K = jnp.linalg.solve(R, B.T @ care(A, B, Q, R))
    else:
        K = np.asarray(control.lqr(A, B, Q, R)[0], dtype=float)
    x0 = np.array([float(meas0.roll), float(meas0.pitch), float(meas0.yaw)])
    return LinearModel(A=A, B=B, Q=Q, R=R, K=K, u_trim=u_trim, x0=x0)


@dataclasses.dataclass(frozen=True)
class LQR:
    """Constant-gain LQR about the initial condition with model feed-forward."""

    name: ClassVar[str] = "lqr"
    Parameters: ClassVar[type] = LqrSection
    DIAGNOSTICS: ClassVar[dict] = {
        "u_feedforward": (SURFACE, "rad", "feed-forward u_ff = u_trim + g0^-1 (y_d'' - A21 (y_d - x0) - A22 y_d')"),
        "u_feedback": (SURFACE, "rad", "feedback K [e; e']"),
    }

    @classmethod
    def build(cls, c: LqrSection, ctx) -> tuple[LQR, LqrParams]:
        m = design(c, ctx)
        g0 = m.B[3:]
        return cls(), LqrParams(
            K=as_array(m.K),
            u_trim=as_array(m.u_trim),
            g0_inv=as_array(np.linalg.inv(g0)),
            A21=as_array(m.A[3:, :3]),
            A22=as_array(m.A[3:, 3:]),
            x0=as_array(m.x0),
        )

    def init(self, p: LqrParams, meas) -> None:
        return None

    def step(self, p: LqrParams, st, t, meas, ref):
        _, _, e, edot = tracking_errors(meas, ref)
        u_ff = p.u_trim + mv(p.g0_inv, ref.y_ddot - mv(p.A21, ref.y - p.x0) - mv(p.A22, ref.y_dot))
        u_fb = mv(p.K, jnp.concatenate([e, edot]))
        return st, plant_input(deflection_command=u_ff + u_fb), dict(u_feedforward=u_ff, u_feedback=u_fb)


CONTROLLER = LQR

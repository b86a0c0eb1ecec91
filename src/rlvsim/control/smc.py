"""Sliding-mode control (SMC) on the paper's attitude model, a baseline.

Per channel the sliding variable is ``s = e' + lambda e`` (``e = y_d - x``; rad/s). On
the model ``x'' = f + g u`` of the nominal vehicle (``dynamics.attitude_model``)

    s' = y_d'' + lambda e' - f - g u - Delta

with ``Delta`` what the model misses (the plant's uncertainty and disturbance). The
deflection is the equivalent control plus a switching term:

    u = g^-1 (y_d'' + lambda e' - f + K sat(s / phi))           (rad)

so that ``s' = -K sat(s/phi) - Delta``: with ``K > |Delta|`` the sliding variable
reaches the boundary layer ``|s| <= phi`` in finite time and stays; on ``s = 0`` the
error decays as ``e' = -lambda e``. ``phi = 0`` is the sign function (ideal sliding
mode; chattering at the sample rate); with ``phi > 0`` the loop inside the layer is
linear, ``s' = -(K/phi) s - Delta``, and the error stays within ``phi |Delta| / (K lambda)``.
``g`` is inverted with ``linalg3.regularised_solve`` (samples counted). docs/baselines.md.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, ClassVar

import jax.numpy as jnp

from rlvsim._pytree import pytree_dataclass
from rlvsim.config import Strict, quantity, quantity_vec
from rlvsim.control._baseline import CHANNEL, as_array, tracking_errors
from rlvsim.control._inversion import REGULARISED, InversionState, ModelInversion
from rlvsim.control.tracking import sgn
from rlvsim.control.tunable import Tunable
from rlvsim.vehicle.model import Vehicle

_DEG = math.pi / 180.0


class SmcSection(Strict):
    """``[controllers.smc]``. Defaults (docs/baselines.md):

    * ``surface_slope`` lambda = 4 1/s: on the surface the error decays at 4 rad/s, the
      bandwidth of the other baselines;
    * ``reaching_gain`` K = 6 deg/s^2 per channel: twice the largest bound of the
      paper's disturbance d(t) (pitch: bias 2.25 + amplitude 0.75 = 3 deg/s^2), so that
      ``K - |d| >= 3 deg/s^2`` drives ``|s|`` down at that rate or faster;
    * ``boundary_layer`` phi = 0.3 deg/s: the loop inside the layer has the bandwidth
      K/phi = 20 rad/s (5 lambda, far below the 1 kHz sampling), and the error it leaves
      is at most ``phi |d| / (K lambda)`` = 0.04 deg; 0 gives the sign function.
    """

    surface_slope: Annotated[tuple[float, ...], quantity_vec("per_second", 3, gt=0), Tunable(0.5, 30.0)] = (
        4.0,
        4.0,
        4.0,
    )
    reaching_gain: Annotated[
        tuple[float, ...], quantity_vec("angular_acceleration", 3, gt=0), Tunable(0.1 * _DEG, 200.0 * _DEG)
    ] = (
        6.0 * _DEG,
        6.0 * _DEG,
        6.0 * _DEG,
    )
    boundary_layer: Annotated[float, quantity("angular_rate", ge=0), Tunable(0.01 * _DEG, 30.0 * _DEG)] = 0.3 * _DEG
    regularisation: Annotated[float, quantity("dimensionless", gt=0, lt=1)] = 1e-6


@pytree_dataclass
class SmcParams:
    nominal: Vehicle
    lam: jnp.ndarray  # (3,) 1/s
    K: jnp.ndarray  # (3,) rad/s^2
    phi: float  # rad/s
    regularisation: float


SmcState = InversionState


@dataclasses.dataclass(frozen=True)
class SMC(ModelInversion):
    """Sliding-mode control with the model's equivalent control and a saturated switching term."""

    name: ClassVar[str] = "smc"
    Parameters: ClassVar[type] = SmcSection
    DIAGNOSTICS: ClassVar[dict] = {
        "s": (CHANNEL, "rad/s", "sliding variable s = e' + lambda e"),
        "switching": (CHANNEL, "rad/s2", "switching term K sat(s/phi)"),
        "regularised": REGULARISED,
    }

    @classmethod
    def build(cls, c: SmcSection, ctx) -> tuple[SMC, SmcParams]:
        return cls(), SmcParams(
            nominal=ctx.vehicle,
            lam=as_array(c.surface_slope),
            K=as_array(c.reaching_gain),
            phi=c.boundary_layer,
            regularisation=c.regularisation,
        )

    def rhs(self, p: SmcParams, meas, ref, f):
        _, _, e, edot = tracking_errors(meas, ref)
        s = edot + p.lam * e
        switching = p.K * sgn(s, p.phi)
        return ref.y_ddot + p.lam * edot - f + switching, dict(s=s, switching=switching)


CONTROLLER = SMC

"""Nonlinear dynamic inversion (NDI) of the paper's attitude model, a baseline.

With the model ``x'' = f(x, x') + g(x) u`` of the nominal vehicle (eq. 13, 20;
``dynamics.attitude_model``) and the tracking error ``e = y_d - x``, the commanded
Euler-angle acceleration and the deflection are

    v = y_d'' + Kd e' + Kp e                   (rad/s^2)
    u = g^-1 (v - f)                           (rad)

so that on the model the error obeys ``e'' + Kd e' + Kp e = 0`` per channel, with
``Kp = omega^2``, ``Kd = 2 zeta omega`` from the stated natural frequency and damping.
``g`` is inverted with ``linalg3.regularised_solve``; the samples where it was ill
conditioned are counted (``n_regularised``, as CAFHC does). docs/baselines.md.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, ClassVar

import jax.numpy as jnp

from rlvsim._pytree import pytree_dataclass
from rlvsim.config import Strict, quantity, quantity_vec
from rlvsim.control._baseline import CHANNEL, as_array, pd_gains, tracking_errors
from rlvsim.control._inversion import REGULARISED, InversionState, ModelInversion
from rlvsim.control.tunable import Tunable
from rlvsim.vehicle.model import Vehicle


class NdiSection(Strict):
    """``[controllers.ndi]``. Defaults: a 4 rad/s, 0.7-damped error response per channel,
    a decade above the fastest command of the paper's cases (0.4 rad/s)."""

    #: omega of the error dynamics e'' + 2 zeta omega e' + omega^2 e = 0, per channel
    natural_frequency: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3, gt=0), Tunable(0.5, 30.0)] = (
        4.0,
        4.0,
        4.0,
    )
    #: zeta of the error dynamics, per channel
    damping: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, gt=0), Tunable(0.2, 3.0)] = (
        0.7,
        0.7,
        0.7,
    )
    #: relative singular value of g below which its inverse is regularised
    regularisation: Annotated[float, quantity("dimensionless", gt=0, lt=1)] = 1e-6


@pytree_dataclass
class NdiParams:
    nominal: Vehicle
    Kp: jnp.ndarray  # (3,) 1/s^2
    Kd: jnp.ndarray  # (3,) 1/s
    regularisation: float


NdiState = InversionState


@dataclasses.dataclass(frozen=True)
class NDI(ModelInversion):
    """Dynamic inversion of the nominal attitude model with PD error dynamics."""

    name: ClassVar[str] = "ndi"
    Parameters: ClassVar[type] = NdiSection
    DIAGNOSTICS: ClassVar[dict] = {
        "v": (CHANNEL, "rad/s2", "commanded Euler-angle acceleration v = y_d'' + Kd e' + Kp e"),
        "f": (CHANNEL, "rad/s2", "model's control-free Euler-angle acceleration f"),
        "regularised": REGULARISED,
    }

    @classmethod
    def build(cls, c: NdiSection, ctx) -> tuple[NDI, NdiParams]:
        Kp, Kd = pd_gains(c.natural_frequency, c.damping)
        return cls(), NdiParams(nominal=ctx.vehicle, Kp=as_array(Kp), Kd=as_array(Kd), regularisation=c.regularisation)

    def rhs(self, p: NdiParams, meas, ref, f):
        _, _, e, edot = tracking_errors(meas, ref)
        v = ref.y_ddot + p.Kd * edot + p.Kp * e
        return v - f, dict(v=v, f=f)


CONTROLLER = NDI

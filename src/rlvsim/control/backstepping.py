"""Backstepping on the paper's attitude model, a baseline.

With ``x1`` the Euler angles and ``x2 = x1'`` the Euler rates, ``x2' = f + g u`` (the
nominal vehicle's model, ``dynamics.attitude_model``). Step 1: ``e1 = y_d - x1`` and
the virtual rate ``alpha = y_d' + c1 e1``; step 2: ``e2 = alpha - x2`` and

    u = g^-1 (alpha' + c2 e2 + e1 - f)                        (rad)
    alpha' = y_d'' + c1 (y_d' - x2)                           (exact: the reference's
                                                               y_d'' and the measured rates)

so that ``e1' = -c1 e1 + e2`` and ``e2' = -c2 e2 - e1``: ``V = (e1^2 + e2^2)/2`` has
``V' = -c1 e1^2 - c2 e2^2``. (The ``e1`` term in ``u`` cancels the cross term of ``V'``;
its coefficient is 1 s^-2 in SI.) In ``e1`` alone: ``e1'' + (c1 + c2) e1' + (c1 c2 + 1) e1 = 0``.
No command filter is needed: ``alpha'`` is known exactly. ``g`` is inverted with
``linalg3.regularised_solve`` (samples counted). docs/baselines.md.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, ClassVar

import jax.numpy as jnp

from rlvsim._pytree import pytree_dataclass
from rlvsim.config import Strict, quantity, quantity_vec
from rlvsim.control._baseline import CHANNEL, as_array, tracking_errors
from rlvsim.control._inversion import REGULARISED, InversionState, ModelInversion
from rlvsim.control.tunable import Tunable
from rlvsim.vehicle.model import Vehicle


class BacksteppingSection(Strict):
    """``[controllers.backstepping]``. Defaults: ``c1 = c2 = 4`` 1/s, each backstepping
    error decaying at the 4 rad/s of the other baselines (``V' <= -8 V``); the angle
    error's poles are then ``-4 +- 1j`` rad/s (natural frequency 4.12 rad/s, damping 0.97)."""

    #: c1: the angle error's gain in the virtual rate alpha = y_d' + c1 e1
    c1: Annotated[tuple[float, ...], quantity_vec("per_second", 3, gt=0), Tunable(0.5, 30.0)] = (4.0, 4.0, 4.0)
    #: c2: the rate error's gain in u
    c2: Annotated[tuple[float, ...], quantity_vec("per_second", 3, gt=0), Tunable(0.5, 30.0)] = (4.0, 4.0, 4.0)
    regularisation: Annotated[float, quantity("dimensionless", gt=0, lt=1)] = 1e-6


@pytree_dataclass
class BacksteppingParams:
    nominal: Vehicle
    c1: jnp.ndarray  # (3,) 1/s
    c2: jnp.ndarray  # (3,) 1/s
    regularisation: float


BacksteppingState = InversionState


@dataclasses.dataclass(frozen=True)
class Backstepping(ModelInversion):
    """Two-step backstepping, exact virtual-control derivative."""

    name: ClassVar[str] = "backstepping"
    Parameters: ClassVar[type] = BacksteppingSection
    DIAGNOSTICS: ClassVar[dict] = {
        "alpha": (CHANNEL, "rad/s", "virtual rate alpha = y_d' + c1 e1"),
        "e2": (CHANNEL, "rad/s", "rate error e2 = alpha - x2"),
        "regularised": REGULARISED,
    }

    @classmethod
    def build(cls, c: BacksteppingSection, ctx) -> tuple[Backstepping, BacksteppingParams]:
        return cls(), BacksteppingParams(
            nominal=ctx.vehicle, c1=as_array(c.c1), c2=as_array(c.c2), regularisation=c.regularisation
        )

    def rhs(self, p: BacksteppingParams, meas, ref, f):
        _, x2, e1, e1dot = tracking_errors(meas, ref)  # e1' = y_d' - x2
        alpha = ref.y_dot + p.c1 * e1
        e2 = alpha - x2
        alpha_dot = ref.y_ddot + p.c1 * e1dot
        return alpha_dot + p.c2 * e2 + e1 - f, dict(alpha=alpha, e2=e2)


CONTROLLER = Backstepping

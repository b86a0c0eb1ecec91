"""Control allocation of a DAVE-ML aerodynamic model: attitude channels -> its surfaces.

rlvsim's plant and controllers work with three control channels, ``aileron``,
``elevator``, ``rudder`` (``PlantState.deflection``, rad; the actuators, their limits and
every controller's command are per channel). A DAVE-ML aerodynamic model may instead name
its own surfaces (NASA's HL-20: two wing flaps, four body flaps, a rudder). A vehicle
file maps the channels onto them, one ``[daveml.surfaces.<model input name>]`` table per
surface:

    surface_k = clip(offset_k + G_ka aileron + G_ke elevator + G_kr rudder, lower_k, upper_k)

with the gains ``G`` dimensionless (deg per deg), the ``offset`` and the ``limits =
[lower, upper]`` angles (optional; default unlimited). A surface with no gain is held at
its offset (a fixed flap setting). The map is part of the aerodynamic model: the plant
evaluates the model at the mapped surfaces, and the model-based controllers see the
channels' effectiveness through it (the Jacobian of the moments in the three channels,
``dynamics.attitude_model.table_moment_model``). Docs: docs/hl20.md, docs/scenarios.md.

This module is the vehicle layer's only allocation; it imports nothing from the layers above.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from rlvsim.config import Q, QVec, Strict

#: the plant's control channels, in ``PlantState.deflection`` order
CHANNELS = ("aileron", "elevator", "rudder")


class SurfaceSection(Strict):
    """One model surface: gains per channel (deg/deg), offset, optional limits."""

    aileron: float = 0.0
    elevator: float = 0.0
    rudder: float = 0.0
    offset: Q("angle", ge=-math.pi, le=math.pi) = 0.0
    limits: QVec("angle", 2, ge=-math.pi, le=math.pi) = None

    @model_validator(mode="after")
    def _check(self):
        for ch in CHANNELS:
            g = getattr(self, ch)
            if not (math.isfinite(g) and abs(g) <= 10.0):
                raise ValueError(f"{ch}: gain {g!r}; allowed: a finite number of degrees per degree, -10..10")
        if self.limits is not None:
            lo, hi = self.limits
            if not lo < hi:
                raise ValueError(f"limits: lower {math.degrees(lo):g} deg must be below upper {math.degrees(hi):g} deg")
            if not lo <= self.offset <= hi:
                raise ValueError(f"offset: {math.degrees(self.offset):g} deg lies outside limits "
                                 f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg")
        return self


@dataclasses.dataclass(frozen=True)
class SurfaceMix:
    """The compiled map (radians): ``names`` (model input names), per surface a gain row
    (aileron, elevator, rudder), an offset and limits. Hashable by value: static under ``jit``."""

    names: tuple[str, ...]
    gains: tuple[tuple[float, float, float], ...]
    offset: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def surfaces(self, deflection) -> jnp.ndarray:
        """The surfaces' deflections (rad, ``names`` order) at channel deflections (3,) rad."""
        G = jnp.asarray(np.array(self.gains, dtype=float).reshape(len(self.names), 3))
        raw = jnp.asarray(np.array(self.offset, dtype=float)) + G @ deflection
        return jnp.clip(raw, jnp.asarray(np.array(self.lower)), jnp.asarray(np.array(self.upper)))

    def rows(self) -> list[dict]:
        """One row per surface (degrees): name, gains, offset, limits (for docs and tables)."""
        return [{"surface": n, **{c: g for c, g in zip(CHANNELS, gains)}, "offset_deg": math.degrees(o),
                 "lower_deg": math.degrees(lo), "upper_deg": math.degrees(hi)}
                for n, gains, o, lo, hi in zip(self.names, self.gains, self.offset, self.lower, self.upper)]


def surface_mix(sections: dict[str, SurfaceSection]) -> SurfaceMix:
    """``SurfaceMix`` of a validated ``[daveml.surfaces]`` table (surface name -> section)."""
    names = tuple(sections)
    return SurfaceMix(
        names=names,
        gains=tuple(tuple(float(getattr(s, c)) for c in CHANNELS) for s in sections.values()),
        offset=tuple(float(s.offset) for s in sections.values()),
        lower=tuple(-math.inf if s.limits is None else float(s.limits[0]) for s in sections.values()),
        upper=tuple(math.inf if s.limits is None else float(s.limits[1]) for s in sections.values()),
    )

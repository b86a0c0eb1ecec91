"""Which of a controller's parameters tuning may change, within which bounds, and how.

A controller's parameter section (its ``Parameters``, a pydantic model of quantities)
marks a field tunable by adding a ``Tunable`` to its annotation, beside its unit::

    natural_frequency: Annotated[
        tuple[float, ...], quantity_vec("angular_rate", 3, gt=0), Tunable(0.5, 30.0)
    ] = (4.0, 4.0, 4.0)

The bounds are in SI units (here rad/s), for every component of a vector field. Tuning
moves each component in an unbounded coordinate ``z``: with ``g`` the logarithm
(``scale="log"``, for positive gains and frequencies: a factor is a step) or the identity
(``scale="linear"``),

    v = g^-1( g(lower) + (g(upper) - g(lower)) sigmoid(z) ),

so that every ``z`` gives a value strictly inside the bounds, and ``z = 0`` is their
(geometric) middle. ``to_coordinate`` is its inverse.

A tunable field must reach the controller's numbers through JAX operations in its
``build`` (``jnp``, not NumPy, on that field), so that ``build`` traced with the field's
values as tracers (``with_values``) gives the parameters as a differentiable function of
them; ``build`` must not branch in Python on a tunable field's value. The rest of
``build`` (a trim, a model at the initial condition) runs on the host as usual.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

SCALES = ("log", "linear")


@dataclasses.dataclass(frozen=True)
class Tunable:
    """A field that tuning may change: its bounds ``lower < upper`` (SI, each component
    of a vector field) and the ``scale`` it moves in (``log``: both bounds positive)."""

    lower: float
    upper: float
    scale: str = "log"

    def __post_init__(self) -> None:
        if self.scale not in SCALES:
            raise ValueError(f"Tunable: scale {self.scale!r}; allowed: {', '.join(SCALES)}")
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise ValueError(f"Tunable: bounds must be finite with lower < upper, got {self.lower}, {self.upper}")
        if self.scale == "log" and self.lower <= 0:
            raise ValueError(f"Tunable: a log scale needs a positive lower bound, got {self.lower}")

    def _g(self, v: Any) -> Any:
        return jnp.log(v) if self.scale == "log" else v

    def from_coordinate(self, z: Any) -> jax.Array:
        """The value (SI) of the coordinate ``z`` (any real), strictly inside the bounds."""
        lo, hi = self._g(jnp.asarray(self.lower)), self._g(jnp.asarray(self.upper))
        g = lo + (hi - lo) * jax.nn.sigmoid(z)
        return jnp.exp(g) if self.scale == "log" else g

    def to_coordinate(self, v: Any) -> np.ndarray:
        """The coordinate of the value ``v`` (SI), which must lie strictly inside the bounds."""
        v = np.asarray(v, dtype=float)
        if np.any(v <= self.lower) or np.any(v >= self.upper):
            raise ValueError(f"value {v.tolist()} is not strictly inside the bounds ({self.lower}, {self.upper})")
        g = np.log(v) if self.scale == "log" else v
        lo = math.log(self.lower) if self.scale == "log" else self.lower
        hi = math.log(self.upper) if self.scale == "log" else self.upper
        u = (g - lo) / (hi - lo)
        return np.log(u) - np.log1p(-u)


@dataclasses.dataclass(frozen=True)
class TunableField:
    """One tunable field of a section: its ``name``, its ``dimension`` (a key of
    ``rlvsim.units.UNITS``), ``size`` (components of a vector field; None for a scalar)
    and its ``Tunable``."""

    name: str
    dimension: str
    size: int | None
    tunable: Tunable


def _dimension(metadata: list[Any]) -> tuple[str | None, int | None]:
    for m in metadata:
        func = getattr(m, "func", None)
        if func is not None and hasattr(func, "dimension"):
            return func.dimension, func.vector
    return None, None


def tunable_fields(section_cls: Any) -> list[TunableField]:
    """The fields of a parameter section (a pydantic model class) marked ``Tunable``, in
    the order of the class. A tunable field must be a quantity (it has a unit)."""
    out = []
    for name, info in getattr(section_cls, "model_fields", {}).items():
        marks = [m for m in info.metadata if isinstance(m, Tunable)]
        if not marks:
            continue
        dimension, vector = _dimension(info.metadata)
        if dimension is None:
            raise TypeError(f"{section_cls.__name__}.{name}: a Tunable field must be a quantity (a unit)")
        out.append(TunableField(name, dimension, vector if vector and vector > 0 else None, marks[0]))
    return out


def controller_tunables(cls: Any) -> list[TunableField]:
    """The tunable fields of controller class ``cls``: its section's (``cls.Parameters``),
    restricted to ``cls.tunable`` (names) where the class declares it, as a law that
    shares another's section does (AFHC's is CAFHC's)."""
    model = getattr(cls, "Parameters", None)
    fields = tunable_fields(model) if model is not None else []
    only = getattr(cls, "tunable", None)
    if only is None:
        return fields
    known = {f.name: f for f in fields}
    missing = [n for n in only if n not in known]
    if missing:
        section = getattr(model, "__name__", "its section")
        raise TypeError(f"{cls.__name__}.tunable: {missing} are not Tunable fields of {section}")
    return [known[n] for n in only]


def quantity_dimensions(section_cls: Any) -> dict[str, tuple[str, int | None]]:
    """Every quantity field of a section: name -> (dimension, vector length or None)."""
    out = {}
    for name, info in getattr(section_cls, "model_fields", {}).items():
        dimension, vector = _dimension(info.metadata)
        if dimension is not None:
            out[name] = (dimension, vector)
    return out


def with_values(section: Any, values: Mapping[str, Any]) -> Any:
    """A copy of ``section`` whose fields ``values`` names hold the given values (SI;
    arrays or tracers), not validated: for tracing ``build`` in them."""
    return section.model_copy(update=dict(values))


def build_traced(cls: Any, section: Any, values: Mapping[str, Any], ctx: Any) -> Any:
    """The controller's numbers from ``cls.build`` with the fields ``values`` names set to
    ``values`` (tracers: a tuned field). What does not depend on them (the model at the
    start, a linearisation) is evaluated on the spot (``jax.ensure_compile_time_eval``),
    not staged into the traced program."""
    with jax.ensure_compile_time_eval():
        return cls.build(with_values(section, values), ctx)[1]


def si_unit(dimension: str) -> str:
    """The unit of ``dimension`` whose factor is 1 (SI)."""
    from rlvsim.units import UNITS

    return next(u for u, f in UNITS[dimension].items() if f == 1.0)


def section_table(section: Any) -> dict[str, Any]:
    """The section as a ``[controllers.NAME]`` table: quantities as ``{value, unit}`` in SI
    units, other fields as they are (None left out), ready to be written as TOML and read
    back by the section's own validation."""
    dims = quantity_dimensions(type(section))
    out: dict[str, Any] = {}
    for name in type(section).model_fields:
        value = getattr(section, name)
        if value is None:
            continue
        if name in dims:
            v = np.asarray(value, dtype=float)
            out[name] = {"value": v.tolist() if v.ndim else float(v), "unit": si_unit(dims[name][0])}
        else:
            out[name] = value
    return out

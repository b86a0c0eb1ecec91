"""Validated input files: quantities with units, and errors that name the field.

Vehicle and scenario files are TOML. Every physical number is an inline table
``{ value = ..., unit = "..." }``; ``Q("mass", gt=0)`` declares such a field: it
checks the unit against the dimension, converts to SI (radians for angles) and
checks the range, so the model holds plain SI floats. Any problem is raised as one
:class:`InputError` whose message names the field (as a dotted path) and what is
allowed.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, get_args, get_origin

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError

from rlvsim.units import UNITS

SI_NAMES = {
    "mass": "kg", "length": "m", "area": "m2", "inertia": "kg*m2", "time": "s", "frequency": "Hz",
    "angle": "rad", "angular_rate": "rad/s", "angular_acceleration": "rad/s2", "velocity": "m/s",
    "acceleration": "m/s2", "dimensionless": "1", "per_angle": "1/rad", "mach": "Mach",
    "per_second": "1/s", "per_second2": "1/s2",
}


class InputError(ValueError):
    """Invalid input: the message names each offending field and what it allows."""


class Strict(BaseModel):
    """Base of every file schema: unknown keys are refused; models are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _bounds_text(dimension, gt, ge, lt, le) -> str:
    unit = SI_NAMES[dimension]
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return " and ".join(parts) + f" {unit}" if parts else ""


def _make_parser(dimension: str, gt, ge, lt, le, vector: int | None):
    table = UNITS[dimension]
    allowed_units = ", ".join(f'"{u}"' for u in table)
    bounds = _bounds_text(dimension, gt, ge, lt, le)

    def parse(raw: Any):
        if not isinstance(raw, dict):
            raise ValueError(f"expected {{ value = ..., unit = ... }} with a unit of {dimension} ({allowed_units})")
        extra = set(raw) - {"value", "unit"}
        if extra:
            raise ValueError(f"unknown key(s) {sorted(extra)} in a quantity; allowed: value, unit")
        if "unit" not in raw:
            raise ValueError(f"missing unit; allowed units of {dimension}: {allowed_units}")
        if "value" not in raw:
            raise ValueError("missing value")
        unit = raw["unit"]
        if unit not in table:
            raise ValueError(f"unit {unit!r} is not a unit of {dimension}; allowed: {allowed_units}")
        value = raw["value"]
        if vector == -1:
            if not isinstance(value, list) or len(value) < 1 or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ValueError(f"value must be a non-empty list of numbers, got {value!r}")
            values = np.array(value, dtype=float)
        elif vector is None:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"value must be a number, got {value!r}")
            values = np.array([float(value)])
        else:
            if not isinstance(value, list) or len(value) != vector or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ValueError(f"value must be a list of {vector} numbers, got {value!r}")
            values = np.array(value, dtype=float)
        si = values * table[unit]
        if not np.all(np.isfinite(si)):
            raise ValueError("value must be finite")
        ok = np.ones_like(si, dtype=bool)
        if gt is not None:
            ok &= si > gt
        if ge is not None:
            ok &= si >= ge
        if lt is not None:
            ok &= si < lt
        if le is not None:
            ok &= si <= le
        if not np.all(ok):
            raise ValueError(f"{value!r} {unit} is out of range; allowed: {bounds}")
        return float(si[0]) if vector is None else tuple(float(v) for v in si)

    return parse


def Q(dimension: str, *, gt=None, ge=None, lt=None, le=None):
    """A scalar quantity field of ``dimension``, stored in SI, range-checked in SI."""
    if dimension not in UNITS:
        raise KeyError(dimension)
    return Annotated[float, BeforeValidator(_make_parser(dimension, gt, ge, lt, le, None))]


def QVec(dimension: str, n: int, *, gt=None, ge=None, lt=None, le=None):
    """A quantity field holding ``n`` numbers of one unit, stored as an SI tuple."""
    return Annotated[tuple[float, ...], BeforeValidator(_make_parser(dimension, gt, ge, lt, le, n))]


def QList(dimension: str, *, gt=None, ge=None, lt=None, le=None):
    """A quantity field holding a non-empty list of numbers of one unit (SI tuple)."""
    return Annotated[tuple[float, ...], BeforeValidator(_make_parser(dimension, gt, ge, lt, le, -1))]


def _model_at(model: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """The schema class reached by following ``loc`` from ``model`` (for messages)."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        while get_origin(ann) is not None and not (isinstance(ann, type) and issubclass(ann, BaseModel)):
            args = [a for a in get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]
            ann = args[0] if args else None
            if ann is None:
                break
        current = ann
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def format_validation_error(err: ValidationError, model: type[BaseModel], source: str) -> str:
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = ".".join(str(p) for p in loc) or "(file)"
        if e["type"] == "extra_forbidden":
            parent = _model_at(model, loc[:-1])
            allowed = ", ".join(parent.model_fields) if parent else "see the documentation"
            lines.append(f"{path}: unknown key; allowed keys here: {allowed}")
        elif e["type"] == "missing":
            lines.append(f"{path}: required field is missing")
        else:
            msg = e["msg"]
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, "):]
            last = str(loc[-1]) if loc else ""
            if last and msg.startswith(f"{last}.") or msg.startswith(f"{last}:"):
                lines.append(msg)  # a section-level check that already names its field
            else:
                lines.append(f"{path}: {msg}")
    return f"{source}: invalid input\n  " + "\n  ".join(lines)


def load_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None


def validate(model: type[BaseModel], data: dict, source: str):
    """Validate ``data`` against ``model``; raise :class:`InputError` naming each bad field."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise InputError(format_validation_error(err, model, source)) from None


def deg(x: float) -> float:
    return math.degrees(x)


def shipped_names(folder: str) -> list[str]:
    """Names of the TOML files shipped in ``rlvsim/<folder>`` (without ``.toml``)."""
    from importlib import resources

    d = resources.files("rlvsim") / folder
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


def resolve_shipped(name_or_path, folders: tuple[str, ...], kind: str) -> Path:
    """A file path, or the shipped ``rlvsim/<folder>/<name>.toml`` of the first folder that has it."""
    from importlib import resources

    p = Path(name_or_path)
    if p.is_file():
        return p
    for folder in folders:
        candidate = resources.files("rlvsim") / folder / f"{name_or_path}.toml"
        if candidate.is_file():
            return Path(str(candidate))
    raise InputError(f"{kind}: {str(name_or_path)!r} is neither a file nor a shipped {kind}; "
                     f"shipped: {', '.join(shipped_names(folders[0]))}")

"""Vehicle parts from tables written in the vehicle's TOML file: aerodynamics and propulsion.

The same machinery as the DAVE-ML parts (``rlvsim.vehicle.daveml_vehicle``), for a
vehicle whose data are tables but not an S-119 file: a ``[aerodynamic_tables]`` and a
``[propulsion_tables]`` section (docs/scenarios.md, "Vehicle files"). Each output is a
sum of **terms**; a term is a gridded table over named inputs, multi-linear between the
breakpoints (``rlvsim.vehicle.daveml.interp.lookup_stacked``, the DAVE-ML reader's), optionally
multiplied by one more input (``times``):

    C = sum_k  T_k(x_k1, x_k2, ...) * m_k

Every breakpoint set and every table carries its unit; they are converted to SI once,
when the file is read. Beyond the breakpoints a table holds its end value
(``extrapolate = "hold"``, the default) or extends its end segment (``"linear"``).

Aerodynamics: outputs the force coefficients in body axes, ``CX, CY, CZ`` (as the DAVE-ML
model's), or with ``force_axes = "wind"`` the drag, side-force and lift coefficients
``CD, CY, CL`` (force = C_BW [-CD, CY, -CL] qbar S, as the linear model's), and the
body-axis moment coefficients ``Cl, Cm, Cn`` about the moment reference centre
(``moment_reference``, body axes, relative to the centre of mass: default 0); inputs
``mach``, ``altitude``, ``airspeed``, ``alpha``, ``beta``, ``aileron``, ``elevator``,
``rudder`` (table axes and factors) and the non-dimensional rates ``p_hat = p b / 2V``,
``q_hat = q c / 2V``, ``r_hat = r b / 2V`` (factors only; rates relative to the air mass).
A term without a factor, or with a rate
factor, is dimensionless (unit ``"1"``); with an angle factor it is per angle
(``"1/rad"`` or ``"1/deg"``).

Propulsion: outputs ``force_x, force_y, force_z`` (a force unit) and ``moment_x,
moment_y, moment_z`` (a moment unit) in body axes, the force acting at the centre of mass
unless a moment is given; inputs ``throttle`` (0..1, ``PlantInput.throttle``),
``altitude``, ``mach``.

Mass properties (``[mass_tables]``): outputs ``mass``, ``Jxx``, ``Jyy``, ``Jzz`` (required)
and ``Jxz``, ``Jxy``, ``Jyz`` over inputs the file names itself (a fuel fraction, a
centre-of-mass position, ...), each given a constant value in ``inputs``; evaluated once,
when the vehicle is read, as a DAVE-ML mass model is (the F-16's inertia as a function of
its CM position). The mass properties are constant during a run.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from typing import TYPE_CHECKING, Any, Literal

import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from rlvsim import linalg3 as la
from rlvsim._pytree import pytree_dataclass, static_field
from rlvsim.config import QVec, Strict, show
from rlvsim.dynamics.rotations import dcm_body_from_wind
from rlvsim.units import UNITS
from rlvsim.vehicle.daveml.interp import Axis, lookup_stacked

#: input -> its dimension (``rlvsim.units.UNITS``); axes of the aerodynamic tables
AERO_AXES = {
    "mach": "mach",
    "altitude": "length",
    "airspeed": "velocity",
    "alpha": "angle",
    "beta": "angle",
    "aileron": "angle",
    "elevator": "angle",
    "rudder": "angle",
    "left_elevon": "angle",
    "right_elevon": "angle",
}
#: inputs that exist only where the vehicle has a ``[control_allocation]`` (rlvsim.vehicle.allocation)
ALLOCATED_AXES = ("left_elevon", "right_elevon")
#: the non-dimensional body rates, factors only
RATE_FACTORS = ("p_hat", "q_hat", "r_hat")
AERO_OUTPUTS = ("CX", "CY", "CZ", "CD", "CL", "Cl", "Cm", "Cn")
#: the force coefficients of each choice of axes
FORCE_AXES = {"body": ("CX", "CY", "CZ"), "wind": ("CD", "CY", "CL")}
PROP_AXES = {"throttle": "dimensionless", "altitude": "length", "mach": "mach"}
PROP_OUTPUTS = {
    "force_x": "force",
    "force_y": "force",
    "force_z": "force",
    "moment_x": "moment",
    "moment_y": "moment",
    "moment_z": "moment",
}
#: largest table: cells per term
MAX_CELLS = 1_000_000


class TermSection(Strict):
    """One term: ``value`` (nested lists, the first index along ``over[0]``; a number when
    ``over`` is empty) in ``unit``, times the input ``times`` (optional)."""

    over: list[str] = []
    value: Any
    unit: str
    times: str | None = None


def _shape(value, where: str) -> tuple[int, ...]:
    """The shape of a nested list of numbers (rectangular), or ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, float, list)):
        raise ValueError(f"{where}: expected numbers (nested lists), got {show(value)}")
    if not isinstance(value, list):
        return ()
    if not value:
        raise ValueError(f"{where}: an empty list; allowed: one number per breakpoint")
    shapes = {_shape(v, where) for v in value}
    if len(shapes) != 1:
        raise ValueError(f"{where}: the rows differ in length; the table must be rectangular")
    return (len(value),) + shapes.pop()


def _term_dimension(term, dim: str, axes: dict[str, str], factors: tuple[str, ...]) -> str | None:
    """The dimension of a term's values: ``dim``, per angle for a coefficient times an
    angle, None where its factor is not allowed."""
    if term.times is None or term.times in factors:
        return dim
    times_dim = axes[term.times]
    if times_dim in ("dimensionless", "mach"):
        return dim
    if times_dim == "angle" and dim == "dimensionless":
        return "per_angle"
    return None


def dimension_of_unit(unit) -> str | None:
    """The dimension (``rlvsim.units.UNITS``) a unit spelling belongs to ("1": dimensionless)."""
    if not isinstance(unit, str):
        return None
    for dim, table in UNITS.items():
        if unit in table:
            return dim
    return None


def free_axes(section) -> dict[str, str]:
    """The inputs of a mass-tables section, named by the file, each with the dimension of
    its given value; refused where a value is malformed or its breakpoints' unit is of
    another dimension."""
    ax = {}
    for var, raw in section.inputs.items():
        if not var.isidentifier():
            raise ValueError(f"inputs.{var}: not a name; allowed: letters, digits and _")
        if not isinstance(raw, dict) or set(raw) != {"value", "unit"}:
            raise ValueError(f"inputs.{var}: expected {{ value = ..., unit = ... }}, got {show(raw)}")
        dim = dimension_of_unit(raw["unit"])
        if dim is None:
            raise ValueError(
                f"inputs.{var}.unit: {show(raw['unit'])} is not a unit; allowed: "
                + ", ".join(f'"{u}"' for t in UNITS.values() for u in t)
            )
        v = raw["value"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"inputs.{var}.value: expected a finite number, got {show(v)}")
        ax[var] = dim
    for var, raw in section.breakpoints.items():
        if breakpoint_input(var, raw) not in ax:
            raise ValueError(
                f"breakpoints.{var}: not an input; give its value in inputs.{var} (given: {', '.join(ax) or 'none'})"
            )
    return ax


def breakpoint_input(name: str, raw) -> str:
    """The input a breakpoint set samples: its ``input`` where given (a second grid over
    the same input, e.g. a coarser Mach grid for the 3-D terms), else its own name."""
    source = raw.get("input", name) if isinstance(raw, dict) else name
    if not isinstance(source, str):
        raise ValueError(f"breakpoints.{name}.input: expected an input's name, got {show(source)}")
    return source


def _tables_section(name: str, axes: dict[str, str] | None, factors: tuple[str, ...], outputs: dict[str, str]):
    """The schema of a ``[..._tables]`` section (outputs: name -> dimension of a plain term)."""
    from pydantic import create_model

    def check(self):
        bps = {}
        ax = axes if axes is not None else free_axes(self)
        for var, raw in self.breakpoints.items():
            if not isinstance(raw, dict) or not {"value", "unit"} <= set(raw) <= {"value", "unit", "input"}:
                raise ValueError(
                    f"breakpoints.{var}: expected {{ value = [...], unit = ... }} (and optionally "
                    f"input = ...), got {show(raw)}"
                )
            source = breakpoint_input(var, raw)
            if source not in ax:
                raise ValueError(
                    f"breakpoints.{var}: {source!r} is not an input of the tables; allowed: "
                    f"{', '.join(ax)} (or a name of your own with input = one of them)"
                )
            if "input" in raw and not var.isidentifier():
                raise ValueError(f"breakpoints.{var}: not a name; allowed: letters, digits and _")
            dim = ax[source]
            unit = raw["unit"]
            if not isinstance(unit, str) or unit not in UNITS[dim]:
                raise ValueError(
                    f"breakpoints.{var}.unit: {show(unit)} is not a unit of {dim}; allowed: "
                    + ", ".join(f'"{u}"' for u in UNITS[dim])
                )
            v = raw["value"]
            if (
                not isinstance(v, list)
                or not v
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
            ):
                raise ValueError(f"breakpoints.{var}.value: expected a non-empty list of numbers, got {show(v)}")
            si = np.asarray(v, dtype=float) * UNITS[dim][unit]
            if not np.all(np.isfinite(si)) or np.any(np.diff(si) <= 0):
                raise ValueError(f"breakpoints.{var}.value: must be finite and strictly increasing, got {show(v)}")
            bps[var] = si
        for out, dim in outputs.items():
            for k, term in enumerate(getattr(self, out)):
                where = f"{out}[{k}]"
                for var in term.over:
                    if var not in bps:
                        raise ValueError(
                            f"{where}.over: {var!r} has no breakpoints; allowed: "
                            f"{', '.join(bps) or '(none given: add [..._tables.breakpoints])'}"
                        )
                if len(set(term.over)) != len(term.over):
                    raise ValueError(f"{where}.over: an input is named twice: {term.over}")
                sampled = [breakpoint_input(v, self.breakpoints[v]) for v in term.over]
                if len(set(sampled)) != len(sampled):
                    raise ValueError(
                        f"{where}.over: two breakpoint sets of the same input: {term.over} sample {sampled}"
                    )
                shape = _shape(term.value, f"{where}.value")
                want = tuple(len(bps[v]) for v in term.over)
                if shape != want:
                    raise ValueError(
                        f"{where}.value: shape {shape} differs from the breakpoints of over = {term.over}: {want}"
                    )
                if int(np.prod(want, dtype=np.int64)) > MAX_CELLS:
                    raise ValueError(f"{where}: {int(np.prod(want))} cells; allowed: at most {MAX_CELLS}")
                if term.times is not None and term.times not in tuple(ax) + factors:
                    raise ValueError(
                        f"{where}.times: {term.times!r} is not an input; allowed: {', '.join(tuple(ax) + factors)}"
                    )
                term_dim = _term_dimension(term, dim, ax, factors)
                if term_dim is None:
                    raise ValueError(
                        f"{where}.times: a {dim} term can be multiplied by "
                        + ("a dimensionless input or an angle" if dim == "dimensionless" else "a dimensionless input")
                        + f"; {term.times!r} is a {ax[term.times]}"
                    )
                if term.unit not in UNITS[term_dim]:
                    raise ValueError(
                        f"{where}.unit: {show(term.unit)} is not a unit of {term_dim}; allowed: "
                        + ", ".join(f'"{u}"' for u in UNITS[term_dim])
                    )
                data = np.asarray(term.value, dtype=float)
                if not np.all(np.isfinite(data)):
                    raise ValueError(f"{where}.value: must be finite")
        if not any(getattr(self, out) for out in outputs):
            raise ValueError(f"no terms: give at least one of {', '.join(outputs)}")
        if axes is None:  # mass tables: every term's outputs are required, at the given inputs
            missing = [out for out in outputs if out in MASS_REQUIRED and not getattr(self, out)]
            if missing:
                raise ValueError(f"{', '.join(missing)}: required (at least one term each)")
        if "force_axes" in type(self).model_fields:
            other = {"body": "wind", "wind": "body"}[self.force_axes]
            wrong = [k for k in FORCE_AXES[other] if k not in FORCE_AXES[self.force_axes] and getattr(self, k)]
            if wrong:
                raise ValueError(
                    f"{', '.join(wrong)}: {other}-axis coefficients, but force_axes = "
                    f"{self.force_axes!r}; allowed: {', '.join(FORCE_AXES[self.force_axes])} (or set "
                    f"force_axes = {other!r})"
                )
        return self

    fields: dict[str, Any] = {"breakpoints": (dict[str, Any], {}), "extrapolate": (Literal["hold", "linear"], "hold")}
    fields.update({out: (list[TermSection], []) for out in outputs})
    if axes is None:
        fields["inputs"] = (dict[str, Any], {})
    if name == "AeroTablesSection":
        fields["moment_reference"] = (QVec("length", 3), (0.0, 0.0, 0.0))
        fields["force_axes"] = (Literal["body", "wind"], "body")
    # a decorated validator, as pydantic's create_model takes it (its annotation says a plain callable)
    validators: dict[str, Any] = {"_check": model_validator(mode="after")(check)}
    return create_model(name, __base__=Strict, __validators__=validators, **fields)


#: mass properties from tables: output -> dimension; the inertia products may be left out
MASS_OUTPUTS = {
    "mass": "mass",
    "Jxx": "inertia",
    "Jyy": "inertia",
    "Jzz": "inertia",
    "Jxz": "inertia",
    "Jxy": "inertia",
    "Jyz": "inertia",
}
MASS_REQUIRED = ("mass", "Jxx", "Jyy", "Jzz")

if TYPE_CHECKING:  # made at import (one field per output); what type checkers see of them

    class _TablesSection(Strict):
        breakpoints: dict[str, Any]
        extrapolate: Literal["hold", "linear"]

        def __getattr__(self, name: str) -> Any: ...

    class AeroTablesSection(_TablesSection):
        moment_reference: tuple[float, ...]
        force_axes: Literal["body", "wind"]

    class PropulsionTablesSection(_TablesSection): ...

    class MassTablesSection(_TablesSection):
        inputs: dict[str, Any]

else:
    AeroTablesSection = _tables_section(
        "AeroTablesSection", AERO_AXES, RATE_FACTORS, {k: "dimensionless" for k in AERO_OUTPUTS}
    )
    PropulsionTablesSection = _tables_section("PropulsionTablesSection", PROP_AXES, (), PROP_OUTPUTS)
    MassTablesSection = _tables_section("MassTablesSection", None, (), MASS_OUTPUTS)


@dataclasses.dataclass(frozen=True, eq=False)
class Term:
    """A compiled term (SI): ``data`` over ``over`` (``Axis`` each), times ``times``."""

    over: tuple[str, ...]
    axes: tuple[Axis, ...]
    data: np.ndarray
    times: str | None
    #: the input each axis samples (``over`` unless a breakpoint set names its ``input``)
    inputs: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, eq=False)
class Tables:
    """The compiled outputs of a tables section: output -> terms. Static under ``jit``,
    compared and hashed by content (``digest``), so the same tables loaded twice share
    one compiled program."""

    outputs: dict[str, tuple[Term, ...]]
    digest: str = ""

    def __hash__(self):
        return hash(self.digest)

    def __eq__(self, other):
        return isinstance(other, Tables) and other.digest == self.digest

    @functools.cached_property
    def _stacks(self) -> tuple[tuple[tuple[Axis, ...], tuple[str, ...], np.ndarray, tuple[tuple[str, int], ...]], ...]:
        """The tables grouped by their axes and inputs: ``(axes, inputs, data stacked (k,
        ...), the (output, term index) of each)``, so that each group's segments are found
        once (``lookup_stacked``) instead of once per table."""
        groups: dict[tuple, list[tuple[str, int, np.ndarray]]] = {}
        for out, terms in self.outputs.items():
            for j, t in enumerate(terms):
                if t.over:
                    groups.setdefault((t.axes, t.inputs or t.over), []).append((out, j, t.data))
        return tuple(
            (
                axes,
                names,
                np.stack([np.asarray(d, dtype=float) for _, _, d in members]),
                tuple((o, j) for o, j, _ in members),
            )
            for (axes, names), members in groups.items()
        )

    def evaluate(self, inputs: dict) -> dict:
        """Every output at ``inputs`` (SI, by input name; traceable). Each output is the sum
        of its terms in their order; the tables on one set of axes are looked up together."""
        looked_up = {}
        for axes, names, data, members in self._stacks:
            values = lookup_stacked(data, axes, [inputs[v] for v in names])
            for row, key in enumerate(members):
                looked_up[key] = values[row]
        result = {}
        for out, terms in self.outputs.items():
            total = jnp.zeros(())
            for j, t in enumerate(terms):
                value = looked_up[(out, j)] if t.over else jnp.asarray(t.data)
                total = total + (value if t.times is None else value * inputs[t.times])
            result[out] = total
        return result


def compile_tables(section, axes: dict[str, str], outputs) -> Tables:
    """``Tables`` of a validated section, in SI."""
    bps = {
        var: np.asarray(raw["value"], dtype=float) * UNITS[axes[breakpoint_input(var, raw)]][raw["unit"]]
        for var, raw in section.breakpoints.items()
    }
    sampled = {var: breakpoint_input(var, raw) for var, raw in section.breakpoints.items()}
    extrapolate = "both" if section.extrapolate == "linear" else "neither"
    compiled = {}
    for out, dim in outputs.items():
        terms = []
        for term in getattr(section, out):
            term_dim = _term_dimension(term, dim, axes, RATE_FACTORS)
            assert term_dim is not None  # the section's check refused a term without one
            data = np.asarray(term.value, dtype=float) * UNITS[term_dim][term.unit]
            terms.append(
                Term(
                    over=tuple(term.over),
                    data=data,
                    times=term.times,
                    inputs=tuple(sampled[v] for v in term.over),
                    axes=tuple(Axis(breakpoints=tuple(bps[v]), extrapolate=extrapolate) for v in term.over),
                )
            )
        compiled[out] = tuple(terms)
    h = hashlib.sha256()
    for out, out_terms in compiled.items():
        for t in out_terms:
            h.update(
                repr(
                    (out, t.over, t.inputs, t.times, [a.breakpoints for a in t.axes], extrapolate, t.data.shape)
                ).encode()
            )
            h.update(np.ascontiguousarray(t.data).tobytes())
    return Tables(outputs=compiled, digest=h.hexdigest())


def body_loads(coefficients, reference_area, span, chord, cm_from_mrc_B, v_air_B, omega_air_B, qbar):
    """Force (N) and moment about the CM (N m) in body axes, and alpha, beta (rad), from
    ``coefficients(V, alpha, beta)`` -> (CX, CY, CZ, Cl, Cm, Cn) about the MRC; the moment
    is moved to the CM: ``M_cm = M_mrc - r x F``, ``r`` = CM - MRC."""
    s = la.dot(v_air_B, v_air_B)
    V = jnp.where(s > 0.0, jnp.sqrt(jnp.where(s > 0.0, s, 1.0)), 0.0)
    alpha = jnp.arctan2(v_air_B[2], jnp.where(V > 0.0, v_air_B[0], 1.0))
    beta = jnp.arcsin(jnp.clip(v_air_B[1] / jnp.where(V > 0.0, V, 1.0), -1.0, 1.0))
    CX, CY, CZ, Cl, Cm, Cn = coefficients(V, alpha, beta)
    qS = qbar * reference_area
    force_B = qS * jnp.stack([CX, CY, CZ])
    moment_mrc_B = qS * jnp.stack([span * Cl, chord * Cm, span * Cn])
    return force_B, moment_mrc_B - la.cross(cm_from_mrc_B, force_B), alpha, beta


@pytree_dataclass
class TomlTableAero:
    """Aerodynamics from ``[aerodynamic_tables]`` (module docstring). ``min_airspeed``
    (m/s) bounds V below in the non-dimensional rates, as the linear model's."""

    reference_area: float
    span: float
    chord: float
    cm_from_mrc_B: jnp.ndarray
    min_airspeed: float
    tables: Tables = static_field()
    force_axes: str = static_field(default="body")
    #: the vehicle's ``[control_allocation]`` (rlvsim.vehicle.allocation): the surfaces
    #: ``left_elevon``, ``right_elevon`` from the channels; None: the tables see the channels only
    allocation: Any = None

    def coefficients(self, airspeed, alpha, beta, omega_air_B, deflection, mach=0.0, altitude=0.0):
        """(CX, CY, CZ, Cl, Cm, Cn): body axes, about the MRC (wind-axis tables rotated)."""
        Vr = jnp.maximum(airspeed, self.min_airspeed)
        surfaces = {} if self.allocation is None else self.allocation.surfaces(deflection)
        out = self.tables.evaluate(
            {
                **surfaces,
                "mach": mach,
                "altitude": altitude,
                "airspeed": airspeed,
                "alpha": alpha,
                "beta": beta,
                "aileron": deflection[0],
                "elevator": deflection[1],
                "rudder": deflection[2],
                "p_hat": omega_air_B[0] * self.span / (2.0 * Vr),
                "q_hat": omega_air_B[1] * self.chord / (2.0 * Vr),
                "r_hat": omega_air_B[2] * self.span / (2.0 * Vr),
            }
        )
        if self.force_axes == "wind":
            CX, CY, CZ = la.mv(dcm_body_from_wind(alpha, beta), jnp.stack([-out["CD"], out["CY"], -out["CL"]]))
        else:
            CX, CY, CZ = out["CX"], out["CY"], out["CZ"]
        return CX, CY, CZ, out["Cl"], out["Cm"], out["Cn"]

    def loads(self, v_air_B, omega_air_B, qbar, deflection, mach=0.0, altitude=0.0):
        return body_loads(
            lambda V, a, b: self.coefficients(V, a, b, omega_air_B, deflection, mach, altitude),
            self.reference_area,
            self.span,
            self.chord,
            self.cm_from_mrc_B,
            v_air_B,
            omega_air_B,
            qbar,
        )


@pytree_dataclass
class TomlTablePropulsion:
    """Propulsion from ``[propulsion_tables]`` (module docstring)."""

    tables: Tables = static_field()

    def loads(self, throttle, altitude, mach):
        out = self.tables.evaluate({"throttle": throttle, "altitude": altitude, "mach": mach})
        force = jnp.stack([out[k] for k in ("force_x", "force_y", "force_z")])
        moment = jnp.stack([out[k] for k in ("moment_x", "moment_y", "moment_z")])
        return force, moment


def used_inputs(section) -> set[str]:
    """The inputs a validated tables section reads (through its breakpoints and factors)."""
    used: set[str] = set()
    for out in AERO_OUTPUTS:
        for term in getattr(section, out, []):
            used.update(breakpoint_input(v, section.breakpoints[v]) for v in term.over)
            if term.times is not None:
                used.add(term.times)
    return used


def toml_table_aero(section, geometry, min_airspeed: float, allocation=None) -> TomlTableAero:
    """``TomlTableAero`` of a validated ``[aerodynamic_tables]``; the moment reference
    centre is ``moment_reference`` (m) from the CM, so CM - MRC = -moment_reference.
    ``allocation``: the vehicle's ``ControlAllocation`` (required where the tables read
    ``left_elevon`` or ``right_elevon``; the vehicle file checks that)."""
    return TomlTableAero(
        reference_area=geometry.reference_area,
        span=geometry.span,
        chord=geometry.chord,
        cm_from_mrc_B=-jnp.asarray(section.moment_reference, dtype=float),
        min_airspeed=float(min_airspeed),
        force_axes=section.force_axes,
        allocation=allocation,
        tables=compile_tables(section, AERO_AXES, {k: "dimensionless" for k in AERO_OUTPUTS}),
    )


def toml_table_propulsion(section) -> TomlTablePropulsion:
    return TomlTablePropulsion(tables=compile_tables(section, PROP_AXES, PROP_OUTPUTS))


def mass_from_tables(section) -> dict[str, float]:
    """Mass (kg) and inertia components (kg m^2) of a validated ``[mass_tables]`` at its
    constant ``inputs`` (evaluated once, when the vehicle is read, as a DAVE-ML mass model)."""
    ax = free_axes(section)
    tables = compile_tables(section, ax, MASS_OUTPUTS)
    inputs = {v: float(raw["value"]) * UNITS[ax[v]][raw["unit"]] for v, raw in section.inputs.items()}
    out = tables.evaluate(inputs)
    return {k: float(np.asarray(out[k])) for k in MASS_OUTPUTS}

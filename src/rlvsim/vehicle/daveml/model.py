"""DAVE-ML (AIAA S-119) file -> ``DavemlModel`` -> pure JAX function.

``load_daveml(path)`` parses a file, resolves every reference (variables, breakpoint
sets, tables), checks table sizes and orders the variables by dependency; anything it
does not support, or any inconsistency, is refused with ``InputError`` naming the file,
the element and its line. The model keeps the file's own units (``units`` of every
variable); ``model(inputs)`` evaluates it. docs/daveml.md lists what is supported.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from types import MappingProxyType

import jax
import jax.numpy as jnp
import numpy as np

from rlvsim.config import InputError
from rlvsim.vehicle.daveml import mathml
from rlvsim.vehicle.daveml._xml import DAVEML_NS, MATHML_NS, Context, local_name, namespace, parse_bytes, read_source, text_of
from rlvsim.vehicle.daveml.interp import EXTRAPOLATE, INTERPOLATE, Axis, lookup

# ---------------------------------------------------------------- the model's parts


@dataclass(frozen=True)
class Variable:
    """A ``variableDef``. ``source``: "input", "constant", "calculation" or "function"."""

    var_id: str
    name: str
    units: str
    source: str
    line: int | None
    initial_value: float | None = None
    min_value: float | None = None
    max_value: float | None = None
    sign: str | None = None
    symbol: str | None = None
    axis_system: str | None = None
    alias: str | None = None
    description: str = ""
    is_input: bool = False
    is_output: bool = False
    is_std_aiaa: bool = False
    is_state: bool = False
    is_state_deriv: bool = False
    is_control: bool = False
    is_disturbance: bool = False
    calculation: object | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Breakpoints:
    """A ``breakpointDef``: strictly increasing values."""

    bp_id: str
    name: str
    units: str | None
    values: tuple[float, ...]
    line: int | None


@dataclass(frozen=True)
class GriddedTable:
    """A ``griddedTableDef``: ``data`` has shape (len(bp) for bp in ``bp_ids``)."""

    gt_id: str
    name: str
    units: str | None
    bp_ids: tuple[str, ...]
    data: tuple[float, ...] = field(repr=False)
    shape: tuple[int, ...]
    line: int | None

    def array(self) -> np.ndarray:
        return np.asarray(self.data, dtype=float).reshape(self.shape)


@dataclass(frozen=True)
class IndependentVar:
    """An ``independentVarRef`` (or ``independentVarPts``)."""

    var_id: str
    lower: float | None
    upper: float | None
    extrapolate: str
    interpolate: str
    line: int | None


@dataclass(frozen=True)
class Function:
    """A ``function``: ``dependent`` = ``table`` looked up at ``independents``."""

    name: str
    independents: tuple[IndependentVar, ...]
    dependent: str
    table: GriddedTable
    line: int | None

    def axes(self, breakpoints: dict[str, Breakpoints]) -> tuple[Axis, ...]:
        return tuple(Axis(breakpoints[bp].values, iv.lower, iv.upper, iv.extrapolate, iv.interpolate)
                     for bp, iv in zip(self.table.bp_ids, self.independents))


@dataclass(frozen=True)
class Signal:
    """A ``signal`` of a static shot: by ``name`` (checkInputs/Outputs) or ``var_id``
    (internalValues)."""

    value: float
    name: str | None = None
    var_id: str | None = None
    units: str | None = None
    tol: float | None = None
    line: int | None = None


@dataclass(frozen=True)
class StaticShot:
    """A ``staticShot`` of ``checkData``."""

    name: str
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    internal: tuple[Signal, ...]
    line: int | None
    ref_id: str | None = None
    description: str = ""


@dataclass(frozen=True)
class Header:
    name: str = ""
    version: str = ""
    description: str = ""


# ---------------------------------------------------------------- parsing helpers

_SPLIT = re.compile(r"[\s,]+")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")



def _attrs(ctx: Context, el, allowed: set[str], required: tuple[str, ...] = ()) -> dict[str, str]:
    values = {}
    for key, value in el.attrib.items():
        local = key.split("}", 1)[-1]
        if key.startswith("{") and not key.startswith("{" + DAVEML_NS):
            continue  # xlink:href and the like: documentation
        if local not in allowed:
            raise ctx.error(el, f'attribute {local}="{value}" is not supported; allowed: '
                                f"{', '.join(sorted(allowed)) or 'none'}")
        values[local] = value
    for key in required:
        if not values.get(key, "").strip():
            raise ctx.error(el, f"attribute {key} is required")
    return values


def _float_attr(ctx: Context, el, attrs: dict, key: str) -> float | None:
    if key not in attrs:
        return None
    text = attrs[key].strip()
    if not _NUMBER.match(text):
        raise ctx.error(el, f'{key}="{attrs[key]}" is not a number')
    return float(text)


def _numbers(ctx: Context, el) -> tuple[float, ...]:
    """Comma/space-separated numbers of an element's text (trailing commas allowed)."""
    out = []
    for token in _SPLIT.split(text_of(el).strip()):
        if not token:
            continue
        if not _NUMBER.match(token):
            raise ctx.error(el, f"{token!r} is not a number; allowed: numbers separated by commas or spaces")
        out.append(float(token))
    return tuple(out)


def _children(ctx: Context, el, allowed: set[str]):
    """Child elements of a DAVE-ML element, each checked against ``allowed``."""
    for child in el:
        ns = namespace(child)
        name = local_name(child)
        if ns not in (DAVEML_NS, None):
            raise ctx.error(child, f"element in namespace {ns!r} is not supported here")
        if name not in allowed:
            raise ctx.error(child, f"element is not supported inside <{local_name(el)}>; allowed: "
                                   f"{', '.join(sorted(allowed))}")
        yield name, child


def _description(el) -> str:
    return " ".join(text_of(el).split())


# ---------------------------------------------------------------- element parsers

_FLAGS = {"isInput": "is_input", "isOutput": "is_output", "isStdAIAA": "is_std_aiaa",
          "isState": "is_state", "isStateDeriv": "is_state_deriv", "isControl": "is_control",
          "isDisturbance": "is_disturbance"}


def _parse_variable(ctx: Context, el) -> dict:
    a = _attrs(ctx, el, {"name", "varID", "units", "axisSystem", "sign", "alias", "symbol",
                         "initialValue", "minValue", "maxValue"}, required=("name", "varID"))
    v = dict(var_id=a["varID"].strip(), name=a["name"], units=a.get("units", ""), line=el.sourceline,
             initial_value=_float_attr(ctx, el, a, "initialValue"),
             min_value=_float_attr(ctx, el, a, "minValue"), max_value=_float_attr(ctx, el, a, "maxValue"),
             sign=a.get("sign"), symbol=a.get("symbol"), axis_system=a.get("axisSystem"),
             alias=a.get("alias"), description="", calculation=None, **{f: False for f in _FLAGS.values()})
    if "units" not in a:
        raise ctx.error(el, "attribute units is required (use \"nd\" for a non-dimensional value)")
    if v["min_value"] is not None and v["max_value"] is not None and v["min_value"] > v["max_value"]:
        raise ctx.error(el, f"minValue {v['min_value']} is above maxValue {v['max_value']}")
    for name, child in _children(ctx, el, {"description", "calculation", "provenance", "provenanceRef",
                                           *_FLAGS}):
        if name == "description":
            v["description"] = _description(child)
        elif name == "calculation":
            if v["calculation"] is not None:
                raise ctx.error(child, "a variableDef has at most one <calculation>")
            v["calculation"] = _parse_calculation(ctx, child)
        elif name in _FLAGS:
            _attrs(ctx, child, set())
            if len(child):
                raise ctx.error(child, "takes no children")
            v[_FLAGS[name]] = True
    return v


def _parse_calculation(ctx: Context, el):
    _attrs(ctx, el, set())
    maths = []
    for child in el:
        name, ns = local_name(child), namespace(child)
        if name == "math" and ns in (MATHML_NS, DAVEML_NS, None):
            maths.append(child)
        elif not (name == "description" and ns in (DAVEML_NS, None)):
            raise ctx.error(child, f"not allowed in <calculation>; allowed: <math xmlns=\"{MATHML_NS}\">")
    if len(maths) != 1:
        raise ctx.error(el, f"<calculation> needs exactly one <math>; found {len(maths)}")
    m = maths[0]
    if len(m) != 1:
        raise ctx.error(m, f"<math> needs exactly one expression; found {len(m)}")
    expr = mathml.parse_expression(ctx, m[0])
    if expr.kind != mathml.NUM:
        raise ctx.error(m[0], "a calculation must give a number, not a boolean")
    return expr


def _parse_breakpoints(ctx: Context, el) -> Breakpoints:
    a = _attrs(ctx, el, {"name", "bpID", "units"}, required=("bpID",))
    vals = None
    for name, child in _children(ctx, el, {"description", "bpVals"}):
        if name == "bpVals":
            _attrs(ctx, child, set())
            vals = _numbers(ctx, child)
            if not vals:
                raise ctx.error(child, "no breakpoint values")
            if any(b <= c for c, b in zip(vals, vals[1:])):
                raise ctx.error(child, f"breakpoints must be strictly increasing; found {vals}")
    if vals is None:
        raise ctx.error(el, "<breakpointDef> needs <bpVals>")
    return Breakpoints(a["bpID"].strip(), a.get("name", ""), a.get("units"), vals, el.sourceline)


def _parse_gridded_table(ctx: Context, el) -> dict:
    a = _attrs(ctx, el, {"name", "gtID", "units"})
    bp_ids, data, data_el = None, None, None
    for name, child in _children(ctx, el, {"description", "provenance", "provenanceRef",
                                           "breakpointRefs", "dataTable"}):
        if name == "breakpointRefs":
            _attrs(ctx, child, set())
            bp_ids = []
            for _, ref in _children(ctx, child, {"bpRef"}):
                bp_ids.append(_attrs(ctx, ref, {"bpID"}, required=("bpID",))["bpID"].strip())
        elif name == "dataTable":
            _attrs(ctx, child, set())
            data, data_el = _numbers(ctx, child), child
    if not bp_ids:
        raise ctx.error(el, "<griddedTableDef> needs <breakpointRefs> with at least one <bpRef>")
    if data is None:
        raise ctx.error(el, "<griddedTableDef> needs a <dataTable>")
    return dict(gt_id=a.get("gtID", "").strip(), name=a.get("name", ""), units=a.get("units"),
                bp_ids=tuple(bp_ids), data=data, line=el.sourceline, el=el, data_el=data_el)


def _independent(ctx: Context, el, a: dict) -> IndependentVar:
    extrap = a.get("extrapolate", "neither")
    if extrap not in EXTRAPOLATE:
        raise ctx.error(el, f'extrapolate="{extrap}" is not supported; allowed: {", ".join(EXTRAPOLATE)}')
    interp = a.get("interpolate", "linear")
    if interp in ("floor", "ceiling"):
        raise ctx.error(el, f'interpolate="{interp}" is not supported: DAVE-ML 2.0 describes floor and '
                            "ceiling in words that contradict their names (its floor takes the next higher "
                            "breakpoint's value), so the reader refuses rather than guess; allowed: "
                            f'{", ".join(INTERPOLATE)}')
    if interp not in INTERPOLATE:
        raise ctx.error(el, f'interpolate="{interp}" is not supported; allowed: {", ".join(INTERPOLATE)}')
    lower, upper = _float_attr(ctx, el, a, "min"), _float_attr(ctx, el, a, "max")
    if lower is not None and upper is not None and lower > upper:
        raise ctx.error(el, f"min {lower} is above max {upper}")
    return IndependentVar(a["varID"].strip(), lower, upper, extrap, interp, el.sourceline)


def _parse_function(ctx: Context, el, tables_by_id: dict, breakpoints: dict, inline_tables: dict) -> Function:
    a = _attrs(ctx, el, {"name"})
    fname = a.get("name", "")
    indep, dep, table = [], None, None
    pts_bps, pts_dep = [], None
    for name, child in _children(ctx, el, {"description", "provenance", "provenanceRef",
                                           "independentVarRef", "dependentVarRef", "functionDefn",
                                           "independentVarPts", "dependentVarPts"}):
        if name == "independentVarRef":
            ca = _attrs(ctx, child, {"varID", "min", "max", "extrapolate", "interpolate"}, required=("varID",))
            indep.append(_independent(ctx, child, ca))
        elif name == "dependentVarRef":
            if dep is not None:
                raise ctx.error(child, "a function has exactly one dependent variable")
            dep = _attrs(ctx, child, {"varID"}, required=("varID",))["varID"].strip()
        elif name == "independentVarPts":
            ca = _attrs(ctx, child, {"varID", "name", "units", "sign", "extrapolate", "interpolate"},
                        required=("varID",))
            indep.append(_independent(ctx, child, ca))
            vals = _numbers(ctx, child)
            if not vals or any(b <= c for c, b in zip(vals, vals[1:])):
                raise ctx.error(child, f"independent values must be strictly increasing; found {vals}")
            pts_bps.append(vals)
        elif name == "dependentVarPts":
            if dep is not None:
                raise ctx.error(child, "a function has exactly one dependent variable")
            dep = _attrs(ctx, child, {"varID", "name", "units", "sign"}, required=("varID",))["varID"].strip()
            pts_dep = (_numbers(ctx, child), child)
        elif name == "functionDefn":
            _attrs(ctx, child, {"name"})
            defs = list(_children(ctx, child, {"griddedTableRef", "griddedTableDef", "description"}))
            defs = [(n, c) for n, c in defs if n != "description"]
            if len(defs) != 1:
                raise ctx.error(child, "<functionDefn> needs exactly one <griddedTableRef> or <griddedTableDef> "
                                       "(ungridded tables are not supported)")
            dname, dchild = defs[0]
            if dname == "griddedTableRef":
                gt_id = _attrs(ctx, dchild, {"gtID"}, required=("gtID",))["gtID"].strip()
                if gt_id not in tables_by_id:
                    raise ctx.error(dchild, f"griddedTableDef gtID={gt_id!r} is not defined; defined: "
                                            f"{', '.join(tables_by_id) or 'none'}")
                table = tables_by_id[gt_id]
            else:
                table = inline_tables[dchild]
    if dep is None:
        raise ctx.error(el, "<function> needs a <dependentVarRef> (or <dependentVarPts>)")
    if not indep:
        raise ctx.error(el, "<function> needs at least one <independentVarRef>")
    if pts_bps:
        if table is not None or len(pts_bps) != len(indep):
            raise ctx.error(el, "a function uses either independentVarPts/dependentVarPts or "
                                "independentVarRef/functionDefn, not both")
        values, dep_el = pts_dep if pts_dep else ((), el)
        shape = tuple(len(b) for b in pts_bps)
        if len(values) != math.prod(shape):
            raise ctx.error(dep_el, f"{len(values)} dependent values for {' x '.join(map(str, shape))} = "
                                    f"{math.prod(shape)} independent points")
        bp_ids = []
        for k, vals in enumerate(pts_bps):
            bp_id = f"{fname or dep}#pts{k}"
            breakpoints[bp_id] = Breakpoints(bp_id, bp_id, None, vals, el.sourceline)
            bp_ids.append(bp_id)
        table = GriddedTable(f"{fname or dep}#table", fname, None, tuple(bp_ids), values, shape, el.sourceline)
    elif table is None:
        raise ctx.error(el, "<function> needs a <functionDefn>")
    if len(indep) != len(table.bp_ids):
        raise ctx.error(el, f"{len(indep)} independentVarRef(s) for table {table.gt_id or table.name!r} with "
                            f"{len(table.bp_ids)} breakpoint set(s) ({', '.join(table.bp_ids)})")
    return Function(fname, tuple(indep), dep, table, el.sourceline)


def _link_table(ctx: Context, raw: dict, breakpoints: dict) -> GriddedTable:
    shape = []
    for bp_id in raw["bp_ids"]:
        if bp_id not in breakpoints:
            raise ctx.error(raw["el"], f"bpRef bpID={bp_id!r} is not a breakpointDef; defined: "
                                       f"{', '.join(breakpoints) or 'none'}")
        shape.append(len(breakpoints[bp_id].values))
    n = math.prod(shape)
    if len(raw["data"]) != n:
        raise ctx.error(raw["data_el"], f"{len(raw['data'])} values for breakpoints "
                                        f"{' x '.join(f'{b}({s})' for b, s in zip(raw['bp_ids'], shape))} "
                                        f"= {n}; the counts must match")
    return GriddedTable(raw["gt_id"], raw["name"], raw["units"], raw["bp_ids"], raw["data"],
                        tuple(shape), raw["line"])


def _parse_signal(ctx: Context, el, where: str) -> Signal:
    _attrs(ctx, el, set())
    got = {}
    for name, child in _children(ctx, el, {"signalName", "signalUnits", "signalValue", "tol", "varID"}):
        if name in got:
            raise ctx.error(child, f"<{name}> appears twice in one <signal>")
        got[name] = (text_of(child).strip(), child)
    if "signalValue" not in got:
        raise ctx.error(el, "<signal> needs a <signalValue>")

    def num(key):
        if key not in got:
            return None
        text, child = got[key]
        if not _NUMBER.match(text):
            raise ctx.error(child, f"{text!r} is not a number")
        return float(text)

    if "signalName" not in got and "varID" not in got:
        raise ctx.error(el, "<signal> needs a <signalName> or a <varID>")
    sig = Signal(value=num("signalValue"), name=got.get("signalName", (None,))[0],
                 var_id=got.get("varID", (None,))[0], units=got.get("signalUnits", (None,))[0],
                 tol=num("tol"), line=el.sourceline)
    if sig.tol is not None and sig.tol < 0:
        raise ctx.error(got["tol"][1], "a tolerance must be >= 0")
    if where == "checkOutputs" and sig.tol is None:
        raise ctx.error(el, "a check output needs a <tol>")
    return sig


def _parse_check_data(ctx: Context, el) -> list[StaticShot]:
    _attrs(ctx, el, set())
    shots = []
    for name, shot in _children(ctx, el, {"staticShot", "provenance", "provenanceRef", "description"}):
        if name != "staticShot":
            continue
        a = _attrs(ctx, shot, {"name", "refID"}, required=("name",))
        parts = {"checkInputs": (), "internalValues": (), "checkOutputs": ()}
        desc = ""
        for part, child in _children(ctx, shot, {"description", "checkInputs", "internalValues",
                                                 "checkOutputs", "provenance", "provenanceRef"}):
            if part == "description":
                desc = _description(child)
            elif part in parts:
                _attrs(ctx, child, set())
                parts[part] = tuple(_parse_signal(ctx, s, part) for _, s in _children(ctx, child, {"signal"}))
        shots.append(StaticShot(a["name"], parts["checkInputs"], parts["checkOutputs"], parts["internalValues"],
                                shot.sourceline, a.get("refID"), desc))
    names = [s.name for s in shots]
    for s in shots:
        if names.count(s.name) > 1:
            raise InputError(f"{ctx.file}:{s.line}: <staticShot name=\"{s.name}\">: two static shots share a name")
    return shots


def _parse_header(ctx: Context, el) -> Header:
    # Documentation: authors, references, modification records. Only a few fields are kept.
    version, desc = "", ""
    for child in el:
        if local_name(child) == "fileVersion":
            version = _description(child)
        elif local_name(child) == "description":
            desc = _description(child)
    return Header(el.get("name", ""), version, desc)


# ---------------------------------------------------------------- the model


_TOP = {"fileHeader", "variableDef", "breakpointDef", "griddedTableDef", "function", "checkData"}


@dataclass(frozen=True, eq=False, repr=False)
class DavemlModel:
    """A parsed, linked DAVE-ML model. Keys are varIDs throughout.

    * ``variables``: varID -> ``Variable`` (file order), with ``units`` as in the file;
    * ``inputs`` / ``outputs``: varIDs; ``defaults``: input varID -> ``initialValue``;
    * ``order``: evaluation order (dependencies first);
    * ``model(inputs)`` / ``model.evaluate(inputs, ...)``: pure JAX, jit/vmap/grad-able.

    The mappings are read-only views; the model never changes after ``load_daveml``.
    """

    file: str
    header: Header
    variables: Mapping[str, Variable]
    breakpoints: Mapping[str, Breakpoints]
    tables: Mapping[str, GriddedTable]
    functions: tuple[Function, ...]
    check_data: tuple[StaticShot, ...]
    order: tuple[str, ...]
    inputs: tuple[str, ...] = field(init=False)
    outputs: tuple[str, ...] = field(init=False)
    defaults: Mapping[str, float] = field(init=False)

    def __post_init__(self):
        def put(key, value):
            object.__setattr__(self, key, value)

        for key in ("variables", "breakpoints", "tables"):
            put(key, MappingProxyType(dict(getattr(self, key))))
        put("inputs", tuple(k for k, v in self.variables.items() if v.source == "input"))
        put("outputs", tuple(k for k, v in self.variables.items() if v.is_output))
        put("defaults", MappingProxyType({k: self.variables[k].initial_value for k in self.inputs
                                          if self.variables[k].initial_value is not None}))
        put("_function_of", {f.dependent: f for f in self.functions})
        put("_axes", {f.dependent: f.axes(self.breakpoints) for f in self.functions})
        put("_data", {f.dependent: f.table.array() for f in self.functions})

    @functools.cached_property
    def jit_all(self):
        """``jax.jit`` of ``evaluate(inputs, variables="all")``, made once per model."""
        return jax.jit(lambda inputs: self.evaluate(inputs, variables="all"))

    def __repr__(self) -> str:
        return (f"DavemlModel({self.file!r}, {len(self.variables)} variables, inputs={list(self.inputs)}, "
                f"outputs={list(self.outputs)})")

    # ---- names

    def units(self, var_id: str) -> str:
        return self._variable(var_id).units

    def var_id(self, name: str) -> str:
        """varID of the variable named ``name`` (the ``name`` attribute)."""
        hits = [k for k, v in self.variables.items() if v.name == name]
        if len(hits) != 1:
            what = "no variable" if not hits else f"{len(hits)} variables ({', '.join(hits)})"
            raise InputError(f"{self.file}: {what} named {name!r}")
        return hits[0]

    def _variable(self, var_id: str) -> Variable:
        if var_id not in self.variables:
            raise InputError(f"{self.file}: {var_id!r} is not a varID of this model")
        return self.variables[var_id]

    # ---- evaluation

    def _resolve_inputs(self, inputs: dict) -> dict:
        unknown = [k for k in inputs if k not in self.inputs]
        if unknown:
            raise InputError(f"{self.file}: inputs {', '.join(map(repr, unknown))} are not inputs of this "
                             f"model; allowed (varIDs): {', '.join(self.inputs)}")
        missing = [k for k in self.inputs if k not in inputs and k not in self.defaults]
        if missing:
            raise InputError(f"{self.file}: inputs {', '.join(missing)} have no initialValue and must be given")
        return {k: jnp.asarray(inputs[k] if k in inputs else self.defaults[k], dtype=float)
                for k in self.inputs}

    def evaluate(self, inputs: dict, *, variables=None) -> dict:
        """Values (arrays, the inputs' broadcast shape) of ``variables`` (varIDs; default the
        outputs; ``"all"`` every variable, file order) given ``inputs`` (varID -> array-like)."""
        wanted = self._wanted(variables)
        env = self._resolve_inputs(inputs)
        shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in env.values())) if env else ()
        for var_id in self.order:
            v = self.variables[var_id]
            if v.source == "input":
                value = env[var_id]
            elif v.source == "constant":
                value = jnp.asarray(v.initial_value, dtype=float)
            elif v.source == "calculation":
                value = jnp.asarray(mathml.evaluate(v.calculation, env), dtype=float)
            else:
                f = self._function_of[var_id]
                value = lookup(self._data[var_id], self._axes[var_id], [env[iv.var_id] for iv in f.independents])
            if v.min_value is not None or v.max_value is not None:
                value = jnp.clip(value, v.min_value, v.max_value)
            env[var_id] = value
        return {k: jnp.broadcast_to(env[k], shape) for k in wanted}

    def _wanted(self, variables) -> tuple[str, ...]:
        if variables is None:
            return self.outputs
        if isinstance(variables, str):
            if variables != "all":
                raise InputError(f"variables: {variables!r} is not supported; allowed: None (the outputs), "
                                 "'all', or a list of varIDs")
            return tuple(self.variables)
        wanted = tuple(variables)
        for k in wanted:
            self._variable(k)
        return wanted

    def __call__(self, inputs: dict) -> dict:
        return self.evaluate(inputs)

    def compile(self, *, keys: str = "varID", variables=None):
        """A pure function ``inputs -> outputs`` (dicts of arrays), keyed by varID or, with
        ``keys="name"``, by the variables' ``name`` attributes (which must then be unique)."""
        if keys not in ("varID", "name"):
            raise InputError(f"keys: {keys!r} is not supported; allowed: 'varID', 'name'")
        wanted = self._wanted(variables)
        if keys == "varID":
            return lambda inputs: self.evaluate(inputs, variables=wanted)
        by_name = {}
        for k, v in self.variables.items():
            if v.name in by_name:
                raise InputError(f"{self.file}:{v.line}: variables {by_name[v.name]} and {k} share the name "
                                 f"{v.name!r}; use keys='varID'")
            by_name[v.name] = k
        names = {k: self.variables[k].name for k in self.variables}

        def fn(inputs: dict) -> dict:
            unknown = [n for n in inputs if n not in by_name]
            if unknown:
                raise InputError(f"{self.file}: {', '.join(map(repr, unknown))} are not variable names; allowed "
                                 f"inputs: {', '.join(names[k] for k in self.inputs)}")
            out = self.evaluate({by_name[n]: x for n, x in inputs.items()}, variables=wanted)
            return {names[k]: x for k, x in out.items()}

        return fn


def _order(ctx: Context, variables: dict, deps: dict, elements: dict) -> tuple[str, ...]:
    placed: dict[str, None] = {}
    pending = list(variables)
    while pending:
        progress = [k for k in pending if all(d in placed for d in deps[k])]
        if not progress:
            # follow unplaced dependencies from the first pending variable to a repeat
            path, k = [], pending[0]
            while k not in path:
                path.append(k)
                k = next(d for d in deps[k] if d not in placed)
            cycle = path[path.index(k):] + [k]
            raise ctx.error(elements[cycle[0]], "dependency cycle: " + " -> ".join(cycle))
        for k in progress:
            placed[k] = None
        pending = [k for k in pending if k not in placed]
    return tuple(placed)


def _load(data: bytes, file: str) -> DavemlModel:
    ctx = Context(file)
    root = parse_bytes(data, file)
    if local_name(root) != "DAVEfunc" or namespace(root) not in (DAVEML_NS, None):
        raise ctx.error(root, f"the root element must be <DAVEfunc xmlns=\"{DAVEML_NS}\">")
    _attrs(ctx, root, set())
    header = Header()
    raw_vars, elements, breakpoints, raw_tables, function_els, shots = {}, {}, {}, [], [], []
    for name, el in _children(ctx, root, _TOP | {"ungriddedTableDef"}):
        if name == "ungriddedTableDef":
            raise ctx.error(el, "ungridded tables are not supported; allowed: griddedTableDef")
        if name == "fileHeader":
            header = _parse_header(ctx, el)
        elif name == "variableDef":
            v = _parse_variable(ctx, el)
            if v["var_id"] in raw_vars:
                raise ctx.error(el, f"varID {v['var_id']!r} is defined twice (first on line "
                                    f"{raw_vars[v['var_id']]['line']})")
            raw_vars[v["var_id"]] = v
            elements[v["var_id"]] = el
        elif name == "breakpointDef":
            bp = _parse_breakpoints(ctx, el)
            if bp.bp_id in breakpoints:
                raise ctx.error(el, f"bpID {bp.bp_id!r} is defined twice")
            breakpoints[bp.bp_id] = bp
        elif name == "griddedTableDef":
            raw_tables.append(_parse_gridded_table(ctx, el))
        elif name == "function":
            function_els.append(el)
        elif name == "checkData":
            if shots:
                raise ctx.error(el, "more than one <checkData>")
            shots = _parse_check_data(ctx, el)
    tables: dict[str, GriddedTable] = {}
    for raw in raw_tables:
        if not raw["gt_id"]:
            raise ctx.error(raw["el"], "a top-level griddedTableDef needs a gtID")
        if raw["gt_id"] in tables:
            raise ctx.error(raw["el"], f"gtID {raw['gt_id']!r} is defined twice")
        tables[raw["gt_id"]] = _link_table(ctx, raw, breakpoints)
    # tables defined inside a functionDefn may be referenced (by gtID) from other functions
    inline: dict = {}
    for el in function_els:
        for defn in el:
            if local_name(defn) != "functionDefn":
                continue
            for tdef in defn:
                if local_name(tdef) == "griddedTableDef":
                    table = _link_table(ctx, _parse_gridded_table(ctx, tdef), breakpoints)
                    inline[tdef] = table
                    if table.gt_id:
                        if table.gt_id in tables:
                            raise ctx.error(tdef, f"gtID {table.gt_id!r} is defined twice")
                        tables[table.gt_id] = table
    functions = tuple(_parse_function(ctx, el, tables, breakpoints, inline) for el in function_els)

    # sources and dependencies
    function_of: dict[str, tuple[Function, object]] = {}
    for f, el in zip(functions, function_els):
        for ref in [f.dependent] + [iv.var_id for iv in f.independents]:
            if ref not in raw_vars:
                raise ctx.error(el, f"varID {ref!r} is not defined by a variableDef")
        if f.dependent in function_of:
            raise ctx.error(el, f"variable {f.dependent!r} is already the output of function "
                                f"{function_of[f.dependent][0].name!r}")
        function_of[f.dependent] = (f, el)
    variables, deps = {}, {}
    for var_id, v in raw_vars.items():
        el = elements[var_id]
        calc = v["calculation"]
        if calc is not None and var_id in function_of:
            raise ctx.error(el, f"is both calculated and the output of function {function_of[var_id][0].name!r}")
        if v["is_input"] and (calc is not None or var_id in function_of):
            raise ctx.error(el, "is marked <isInput/> but is also calculated or the output of a function")
        if calc is not None:
            source, d = "calculation", mathml.references(calc)
            for ref in d:
                if ref not in raw_vars:
                    line = next((r.line for r in _refs(calc) if r.var_id == ref), el.sourceline)
                    raise InputError(f"{file}:{line}: <ci>{ref}</ci>: varID {ref!r} (used in the calculation "
                                     f"of {var_id!r}) is not defined by a variableDef")
        elif var_id in function_of:
            source, d = "function", [iv.var_id for iv in function_of[var_id][0].independents]
        elif v["is_input"] or v["initial_value"] is None:
            source, d = "input", []  # DAVE-ML: a variable neither calculated nor given a value is an input
        else:
            source, d = "constant", []
        deps[var_id] = list(dict.fromkeys(d))
        variables[var_id] = Variable(source=source, **{k: val for k, val in v.items()})
    order = _order(ctx, variables, deps, elements)
    return DavemlModel(file, header, variables, breakpoints, tables, functions, tuple(shots), order)


def _refs(expr):
    if isinstance(expr, mathml.Ref):
        yield expr
    elif isinstance(expr, mathml.Apply):
        for a in expr.args:
            yield from _refs(a)
    elif isinstance(expr, mathml.Piecewise):
        for value, cond in expr.pieces:
            yield from _refs(value)
            yield from _refs(cond)
        if expr.otherwise is not None:
            yield from _refs(expr.otherwise)


def load_daveml(source) -> DavemlModel:
    """Parse, link and check a DAVE-ML file (a path, or a Traversable)."""
    data, file = read_source(source)
    return _load(data, file)


def loads_daveml(text: str | bytes, file: str = "<string>") -> DavemlModel:
    """As ``load_daveml``, from the file's text (``file`` names it in messages)."""
    return _load(text.encode() if isinstance(text, str) else text, file)


SHIPPED = ("F16_aero", "F16_prop", "F16_inertia", "F16_control", "F16_gnc")


def shipped_daveml(name: str):
    """Path (Traversable) of a shipped DAVE-ML file: one of ``SHIPPED``."""
    if name not in SHIPPED:
        raise InputError(f"DAVE-ML model: {name!r} is not shipped; allowed: {', '.join(SHIPPED)}")
    return resources.files("rlvsim.vehicle") / "data" / "f16" / f"{name}.dml"

"""Validated input files: one loader, quantities with units, errors that name the field.

Every TOML file rlvsim reads (scenario, vehicle, campaign) goes through
:func:`load_toml`, which turns a missing or unreadable file, bytes that are not
UTF-8, TOML syntax errors, too deep nesting, too large files, arrays, strings and
integers into one :class:`InputError` naming the file and, where there is one,
the field. Schemas derive from :class:`Strict`: unknown keys are refused and no
type is coerced (``runs = "4"``, ``seed = true`` and ``enabled = "off"`` are errors).

Every physical number is an inline table ``{ value = ..., unit = "..." }``;
``Q("mass", gt=0)`` declares such a field (``Annotated[float, quantity("mass", gt=0)]``
in the package's own schemas, the same annotation in a form type checkers read): it
checks the unit against the dimension, converts to SI (radians for angles) and checks
the range, so the model holds plain SI floats.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
import unicodedata
from pathlib import Path
from typing import Annotated, Any, get_args

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError
from pydantic_core import ErrorDetails

from rlvsim.units import UNITS

SI_NAMES = {
    "mass": "kg",
    "length": "m",
    "area": "m2",
    "inertia": "kg*m2",
    "time": "s",
    "frequency": "Hz",
    "angle": "rad",
    "angular_rate": "rad/s",
    "angle_random_walk": "rad/s^0.5",
    "angular_acceleration": "rad/s2",
    "velocity": "m/s",
    "acceleration": "m/s2",
    "dimensionless": "1",
    "per_angle": "1/rad",
    "mach": "Mach",
    "per_second": "1/s",
    "per_second2": "1/s2",
    "force": "N",
    "moment": "N*m",
}

#: limits of what an input file may hold (each refused with an InputError naming the field)
MAX_FILE_BYTES = 4 * 1024 * 1024
MAX_DEPTH = 16  # nesting of tables and arrays
MAX_ARRAY = 100_000  # items of one array
MAX_STRING = 10_000  # characters of one string
MAX_KEY = 128  # characters of one key
INT64 = (-(2**63), 2**63 - 1)  # TOML's integers (TOML 1.0: larger ones must be refused)
#: a name (scenario, vehicle, campaign): printable, no control characters, at most this long
MAX_NAME = 128


class InputError(ValueError):
    """Invalid input: the message names each offending field and what it allows.

    ``source`` is the file (or what stood for it), ``problems`` a list of
    ``(field, text)``; :meth:`lines` gives one ``FILE: field: text`` line per problem.
    """

    def __init__(self, message: str, *, source: str | None = None, problems: list[tuple[str, str]] | None = None):
        super().__init__(message)
        self.source = source
        self.problems = list(problems or [])

    @classmethod
    def at(cls, source: str, field: str | None, text: str) -> InputError:
        """One problem of ``field`` (None: the whole file) in ``source``."""
        head = f"{source}: {field}" if field else str(source)
        return cls(f"{head}: {text}", source=source, problems=[(field or "", text)])

    def lines(self) -> list[str]:
        if self.problems:
            return [f"{self.source}: {f}: {t}" if f else f"{self.source}: {t}" for f, t in self.problems]
        return [line.strip() for line in str(self).splitlines() if line.strip()]


class Strict(BaseModel):
    """Base of every file schema: unknown keys are refused, types are not coerced; frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def show(value: Any, limit: int = 60) -> str:
    """A value for a message: its repr, shortened to about ``limit`` characters."""
    text = ("true" if value else "false") if isinstance(value, bool) else repr(value)
    return text if len(text) <= limit else text[:limit] + " ..."


_TOML_TYPES = {bool: "boolean", int: "integer", float: "float", str: "string", dict: "table", list: "array"}


def toml_type(value: Any) -> str:
    return _TOML_TYPES.get(type(value), type(value).__name__)


def a_toml_type(value: Any) -> str:
    """``an integer``, ``a string``, ...: the value's TOML type with its article."""
    t = toml_type(value)
    return ("an " if t[0] in "aeiou" else "a ") + t


def check_name(value: str, what: str = "name") -> str:
    """A name: 1..MAX_NAME printable characters, no control characters (NUL, newline, ...)."""
    if not 1 <= len(value) <= MAX_NAME:
        raise ValueError(f"{len(value)} characters; allowed: 1..{MAX_NAME} printable characters")
    bad = [c for c in value if unicodedata.category(c).startswith("C")]
    if bad:
        raise ValueError(f"{show(value)} holds the control character {bad[0]!r}; allowed: printable characters")
    return value


_SAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_file_stem(name: str, max_len: int = 100) -> str:
    """A file-name stem from a user's name: only ``A-Za-z0-9._+-`` (other runs of characters
    become ``_``), starting with none of ``._-`` (``../x`` -> ``x``), at most
    ``max_len`` characters, never empty."""
    stem = _SAFE.sub("_", str(name)).lstrip("._-")[:max_len]
    return stem or "unnamed"


def output_path(folder: str | Path, *parts: str, suffix: str = "") -> Path:
    """``folder/<safe stem of the joined parts><suffix>``, checked to resolve inside ``folder``."""
    folder = Path(folder)
    path = folder / (safe_file_stem("_".join(parts)) + suffix)
    if not path.resolve().is_relative_to(folder.resolve()):  # the stem has no separator: never
        raise InputError(f"--out: {path} would lie outside {folder}")
    return path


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
        if not isinstance(unit, str):
            raise ValueError(
                f"unit must be a string, got {a_toml_type(unit)}; allowed units of {dimension}: {allowed_units}"
            )
        if unit not in table:
            raise ValueError(f"unit {show(unit)} is not a unit of {dimension}; allowed: {allowed_units}")
        value = raw["value"]
        if vector == -1:
            if not isinstance(value, list) or len(value) < 1 or not all(_is_number(v) for v in value):
                raise ValueError(f"value must be a non-empty list of numbers, got {show(value)}")
        elif vector is None:
            if not _is_number(value):
                raise ValueError(f"value must be a number, got {show(value)}")
        else:
            if not isinstance(value, list) or len(value) != vector or not all(_is_number(v) for v in value):
                raise ValueError(f"value must be a list of {vector} numbers, got {show(value)}")
        numbers = value if isinstance(value, list) else [value]
        try:
            values = np.array([float(v) for v in numbers], dtype=float)
        except OverflowError:
            raise ValueError(f"value {show(value)} is too large for a float; allowed: {bounds or 'finite'}") from None
        with np.errstate(over="ignore", invalid="ignore"):
            si = values * table[unit]
        if not np.all(np.isfinite(si)):
            raise ValueError(f"value must be finite, got {show(value)} {unit}; allowed: {bounds or 'finite'}")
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
            raise ValueError(f"{show(value)} {unit} is out of range; allowed: {bounds}")
        return float(si[0]) if vector is None else tuple(float(v) for v in si)

    # what the field holds, for tools that read a section back (rlvsim.control.tunable)
    parse.dimension = dimension  # type: ignore[attr-defined]
    parse.vector = vector  # type: ignore[attr-defined]
    return parse


def whole_multiple(k: float) -> bool:
    """``k`` (a ratio of two times) is a finite whole number >= 1, to 1e-6 relative."""
    return math.isfinite(k) and k >= 0.5 and abs(k - round(k)) <= 1e-6 * max(1.0, k)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_dimension(dimension) -> str:
    """``dimension`` if it names a dimension of :data:`rlvsim.units.UNITS`; else a
    ``ValueError`` naming it, the closest name (if one is close) and every allowed name.
    Called by :func:`Q`, :func:`QVec` and :func:`QList`, so a misspelt dimension fails where
    the schema is defined (at import), not when a file is read."""
    if isinstance(dimension, str) and dimension in UNITS:
        return dimension
    allowed = sorted(UNITS)
    hint = ""
    if isinstance(dimension, str):
        close = difflib.get_close_matches(
            dimension.strip().lower().replace(" ", "_").replace("-", "_"), allowed, n=1, cutoff=0.6
        )
        hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(f"unknown dimension {dimension!r}{hint}; allowed: {', '.join(allowed)}")


def quantity(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> BeforeValidator:
    """The validator of a scalar quantity field of ``dimension``, stored in SI, range-checked
    in SI: ``mass: Annotated[float, quantity("mass", gt=0)]`` (the form type checkers read;
    ``Q("mass", gt=0)`` is the same annotation). ``dimension``: a key of
    :data:`rlvsim.units.UNITS` (docs/units.md), else ``ValueError``."""
    check_dimension(dimension)
    return BeforeValidator(_make_parser(dimension, gt, ge, lt, le, None))


def quantity_vec(
    dimension: str,
    n: int,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> BeforeValidator:
    """The validator of a field holding ``n`` numbers of one unit, stored as an SI tuple:
    ``Annotated[tuple[float, ...], quantity_vec("time", 3)]`` (= ``QVec("time", 3)``)."""
    check_dimension(dimension)
    return BeforeValidator(_make_parser(dimension, gt, ge, lt, le, n))


def quantity_list(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> BeforeValidator:
    """The validator of a field holding a non-empty list of numbers of one unit (SI tuple):
    ``Annotated[tuple[float, ...], quantity_list("angle")]`` (= ``QList("angle")``)."""
    check_dimension(dimension)
    return BeforeValidator(_make_parser(dimension, gt, ge, lt, le, -1))


# Q, QVec and QList return the annotation itself (``x: Q("mass")``): shorter, and what
# docs/controllers.md shows, but a call in an annotation is opaque to type checkers, so the
# package's own schemas spell it ``Annotated[float, quantity(...)]``.
def Q(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A scalar quantity field of ``dimension``, stored in SI, range-checked in SI.
    ``dimension``: a key of :data:`rlvsim.units.UNITS` (docs/units.md), else ``ValueError``."""
    return Annotated[float, quantity(dimension, gt=gt, ge=ge, lt=lt, le=le)]


def QVec(
    dimension: str,
    n: int,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A quantity field holding ``n`` numbers of one unit, stored as an SI tuple.
    ``dimension``: a key of :data:`rlvsim.units.UNITS` (docs/units.md), else ``ValueError``."""
    return Annotated[tuple[float, ...], quantity_vec(dimension, n, gt=gt, ge=ge, lt=lt, le=le)]


def QList(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A quantity field holding a non-empty list of numbers of one unit (SI tuple).
    ``dimension``: a key of :data:`rlvsim.units.UNITS` (docs/units.md), else ``ValueError``."""
    return Annotated[tuple[float, ...], quantity_list(dimension, gt=gt, ge=ge, lt=lt, le=le)]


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
        current = _inner_model(field.annotation)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _inner_model(ann):
    """The first schema class inside an annotation (``Model | None``, ``list[Model]``,
    ``Annotated[...]``, nested), or None."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in get_args(ann):
        found = _inner_model(arg)
        if found is not None:
            return found
    return None


_ALLOWED_WORDS = {
    "a valid list": "an array",
    "a valid string": "a string",
    "a valid integer": "an integer",
    "a valid number": "a number (integer or float)",
    "a valid boolean": "true or false",
    "a valid tuple": "an array",
}


def _pydantic_text(e: ErrorDetails) -> str:
    """A pydantic error's message in the project's form: what is wrong; what is allowed."""
    msg = e["msg"]
    if msg.startswith("Value error, "):
        return msg[len("Value error, ") :]
    if msg.startswith("Input should be "):
        got = e.get("input")
        allowed = msg[len("Input should be ") :]
        allowed = re.sub(r"^a valid dictionary( or instance of \w+)?$", "a table", allowed)
        allowed = _ALLOWED_WORDS.get(allowed, allowed)
        return f"{show(got)} ({toml_type(got)}) is not allowed; allowed: {allowed}"
    if msg.startswith("Assertion failed, "):
        return msg[len("Assertion failed, ") :]
    return msg


def validation_problems(err: ValidationError, model: type[BaseModel]) -> list[tuple[str, str]]:
    """``(field, text)`` for each error of ``err`` (fields as dotted paths)."""
    problems = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
        if e["type"] == "extra_forbidden":
            parent = _model_at(model, loc[:-1])
            allowed = ", ".join(parent.model_fields) if parent else "see the documentation"
            problems.append((path, f"unknown key; allowed keys here: {allowed}"))
        elif e["type"] == "missing":
            problems.append((path, "required field is missing"))
        else:
            msg = _pydantic_text(e)
            last = str(loc[-1]) if loc else ""
            head, sep, text = msg.partition(": ")
            names_field = (
                sep
                and " " not in head.replace(", ", ",")
                and (not loc or head.startswith(f"{last}.") or head == last or head.startswith(f"{last},"))
            )
            parent = _model_at(model, loc) if sep else None
            if names_field:  # a section- or file-level check that already names its field
                problems.append((head, text))
            elif parent is not None and head in parent.model_fields:  # a model check naming one of its keys
                problems.append((f"{path}.{head}" if path else head, text))
            else:
                problems.append((path, msg))
    return problems


def _format(source: str, problems: list[tuple[str, str]]) -> str:
    lines = [f"{f or '(file)'}: {t}" for f, t in problems]
    return f"{source}: invalid input\n  " + "\n  ".join(lines)


def format_validation_error(err: ValidationError, model: type[BaseModel], source: str) -> str:
    return _format(source, validation_problems(err, model))


def _is_file(path: Path) -> bool:
    """``path.is_file()``, False for names the system refuses (too long, NUL)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def _decode(path: Path, data: bytes) -> str:
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]  # a UTF-8 byte-order mark
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = ""
        if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
            hint = " (it looks like UTF-16)"
        elif b"\x00" in data[:1024]:
            hint = " (it looks like a binary or UTF-16 file)"
        raise InputError.at(
            str(path),
            None,
            f"not UTF-8 text{hint}: byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start}; allowed: a TOML file encoded in UTF-8",
        ) from None


def _check_tree(value: Any, source: str, path: str, depth: int):
    """Refuse what the schemas cannot check cheaply: depth, sizes, integers beyond 64 bits."""
    where = path or None
    if depth > MAX_DEPTH:
        raise InputError.at(source, where, f"nested more than {MAX_DEPTH} levels deep; allowed: <= {MAX_DEPTH}")
    if isinstance(value, bool):
        return
    if isinstance(value, int):
        if not INT64[0] <= value <= INT64[1]:
            digits = len(str(abs(value))) if abs(value) < 10**4000 else "over 4000"
            raise InputError.at(
                source,
                where,
                f"integer of {digits} digits is out of TOML's 64-bit range; "
                f"allowed: -2^63..2^63-1 (use a float such as 1e20 for large values)",
            )
    elif isinstance(value, str):
        if len(value) > MAX_STRING:
            raise InputError.at(source, where, f"string of {len(value)} characters; allowed: <= {MAX_STRING}")
    elif isinstance(value, list):
        if len(value) > MAX_ARRAY:
            raise InputError.at(source, where, f"array of {len(value)} items; allowed: <= {MAX_ARRAY}")
        for i, v in enumerate(value):
            _check_tree(v, source, f"{path}[{i}]", depth + 1)
    elif isinstance(value, dict):
        for k, v in value.items():
            if len(k) > MAX_KEY:
                raise InputError.at(source, where, f"key {show(k, 40)} of {len(k)} characters; allowed: <= {MAX_KEY}")
            _check_tree(v, source, f"{path}.{k}" if path else k, depth + 1)


def read_input_file(path: str | Path, kind: str = "a TOML file", max_bytes: int | None = None) -> bytes:
    """The bytes of an input file: a missing, unreadable, odd (a folder, a name too long)
    or oversized file is an :class:`InputError` naming it. Every input file of rlvsim is
    read here (TOML through :func:`load_toml`, DAVE-ML through its reader)."""
    max_bytes = MAX_FILE_BYTES if max_bytes is None else max_bytes
    path = Path(path)
    source = str(path)
    if not _is_file(path):
        try:
            there = path.exists()
        except (OSError, ValueError):
            there = False
        raise InputError.at(source, None, f"not a regular file; allowed: {kind}" if there else "no such file")
    try:
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError.at(source, None, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise InputError.at(
            source,
            None,
            f"larger than {max_bytes // 1024 // 1024} MiB; allowed: smaller "
            "files (an input file holds settings, not data)"
            if kind == "a TOML file"
            else f"larger than {max_bytes // 1024 // 1024} MiB; allowed: {kind} of at most that size",
        )
    return data


def load_toml(path: str | Path) -> dict:
    """Read a TOML file: every way it can fail is an :class:`InputError` naming the file
    (and the field, for a value beyond the limits above)."""
    path = Path(path)
    source = str(path)
    data = read_input_file(path)
    text = _decode(path, data)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError.at(source, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError.at(
            source, None, f"not valid TOML here: arrays or tables nested too deep; allowed: <= {MAX_DEPTH} levels"
        ) from None
    except (ValueError, OverflowError, MemoryError) as exc:  # e.g. an integer of more than 4300 digits
        msg = str(exc).split(";")[0]
        raise InputError.at(source, None, f"not valid TOML here: {msg}; allowed: integers in -2^63..2^63-1") from None
    _check_tree(doc, source, "", 0)
    return doc


def validate(model: type[BaseModel], data: dict, source: str):
    """Validate ``data`` against ``model``; raise :class:`InputError` naming each bad field."""
    if not isinstance(data, dict):
        raise InputError.at(source, None, f"expected a table, got {a_toml_type(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        problems = validation_problems(err, model)
        raise InputError(_format(source, problems), source=source, problems=problems) from None
    except RecursionError:
        raise InputError.at(source, None, f"nested too deep; allowed: <= {MAX_DEPTH} levels") from None


def deg(x: float) -> float:
    return math.degrees(x)


def shipped_names(folder: str) -> list[str]:
    """Names of the TOML files shipped in ``rlvsim/<folder>`` (without ``.toml``)."""
    from importlib import resources

    d = resources.files("rlvsim") / folder
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


_SHIPPED_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,127}")


def shipped_path(name: str, folders: tuple[str, ...]) -> Path | None:
    """The shipped ``rlvsim/<folder>/<name>.toml`` of the first folder that has it (None: none)."""
    from importlib import resources

    if not isinstance(name, str) or not _SHIPPED_NAME.fullmatch(name):
        return None
    for folder in folders:
        candidate = resources.files("rlvsim") / folder / f"{name}.toml"
        if candidate.is_file():
            return Path(str(candidate))
    return None


def resolve_shipped(name_or_path, folders: tuple[str, ...], kind: str) -> Path:
    """A file path, or the shipped ``rlvsim/<folder>/<name>.toml`` of the first folder that has it."""
    p = Path(name_or_path)
    if _is_file(p):
        return p
    found = shipped_path(str(name_or_path), folders)
    if found is not None:
        return found
    raise InputError(
        f"{kind}: {show(str(name_or_path))} is neither a file nor a shipped {kind}; "
        f"shipped: {', '.join(shipped_names(folders[0]))}",
        source=kind,
        problems=[
            (
                "",
                f"{show(str(name_or_path))} is neither a file nor a shipped "
                f"{kind}; allowed: a TOML path or one of "
                f"{', '.join(shipped_names(folders[0]))}",
            )
        ],
    )


def looks_like_path(ref: str) -> bool:
    return ref.endswith(".toml") or "/" in ref or "\\" in ref


def resolve_reference(
    ref: str, base_dir: Path | None, folders: tuple[str, ...], kind: str, source: str, field: str
) -> Path:
    """A file named inside another file (``source``, key ``field``): a path (ends in ``.toml``
    or holds a ``/``) is relative to ``base_dir``, the folder of ``source``, only (the
    current folder when ``base_dir`` is None); any other string is a shipped name."""
    shipped = shipped_names(folders[0])
    if looks_like_path(ref):
        p = Path(ref)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        if _is_file(p):
            return p
        raise InputError.at(
            source,
            field,
            f"no such file {show(str(p), 200)} (a path is relative to the folder "
            f"of the file that names it); allowed: an existing TOML file or a shipped {kind} "
            f"({', '.join(shipped)})",
        )
    found = shipped_path(ref, folders)
    if found is None:
        raise InputError.at(
            source,
            field,
            f"{show(ref)} is not a shipped {kind}; allowed: "
            f"{', '.join(shipped)}, or a path to a TOML file (ending in .toml)",
        )
    return found


def check_file_reference(kind: str):
    """A pydantic validator for a field naming a shipped ``kind`` or a TOML path: 1..4096
    characters, no NUL (checked before any file system call)."""

    def check(v):
        if not 1 <= len(v) <= 4096 or "\x00" in v:
            raise ValueError(
                f"{len(v)} characters or a NUL; allowed: a shipped {kind} name or a path to a "
                "TOML file (1..4096 characters)"
            )
        return v

    return check

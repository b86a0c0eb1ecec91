"""Compiled runs kept on disk, so that a new process skips tracing as well as compiling.

JAX's persistent compilation cache (``rlvsim._cache``) keys a program by its HLO, so a
new process must still trace the closed loop and lower it before it can find the
program: 0.9 s of the 4-s first call of a shipped scenario (docs/benchmarks.md, "Cold
start"). This module keeps the compiled program of a run itself (JAX's
``serialize_executable``) under a key made of everything the trace depends on:

* the program's function (module and name) and rlvsim's own files (a hash of every file
  of the installed package: code and data);
* JAX's version, the backend, the device, the ``XLA_FLAGS`` and, on CPU, the processor's
  instruction-set flags (a program compiled for one processor may not run on another);
* JAX's tracing configuration (``jax._src.config.trace_context``: 64-bit types, dtype
  promotion, debugging checks);
* the argument's structure: its PyTree, with every static field written out in full
  (``_canonical``), and the shape, dtype and weak type of every leaf.

A static field of a kind ``_canonical`` cannot write out deterministically (a user's
controller, defined outside rlvsim, whose code is not in the hash; a function defined
in a function) makes the run unkeyable: it is compiled as before, through JAX's own
cache. So is a run under a JAX transformation, in float32, or with ``jax.disable_jit``.

The files are ``rlvsim._cache.RUNS_SUBDIR`` under the compilation cache's folder. The
cache is on where ``enable_compilation_cache()`` turned it on with that one (rlvsim's
commands and campaign workers). The test suite keeps it off (``runs=False``): a test
that patches a function of the loop changes the trace but not the key, and a process
that patches rlvsim should turn the cache off the same way. Like JAX's cache, a file is
trusted code: it is loaded as an executable. An entry that fails to load is removed and
compiled again.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import os
import pickle
import sys
import tempfile
import types
import warnings
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np

#: bumped when the file layout changes
FORMAT = 1
#: what the cache did in this process: ``compiled`` (and stored), ``loaded`` (from a file),
#: ``refused`` (unkeyable, compiled by JAX as usual), ``failed`` (a file that did not load),
#: ``unstored`` (compiled, but its file could not be written)
counts: dict[str, int] = {"compiled": 0, "loaded": 0, "refused": 0, "failed": 0, "unstored": 0}

#: the loaded runs this process keeps (the most recently used): a long-lived process, a
#: campaign worker, does not grow with every run it has flown
KEEP = 16
_loaded: OrderedDict[str, Any] = OrderedDict()  # key -> jax.stages.Compiled


class _Unkeyable(Exception):
    """A static field this module cannot write out deterministically."""


def folder() -> Path | None:
    """The run cache's folder, or None while it is off."""
    from rlvsim import _cache

    runs = _cache.runs_folder()
    return None if runs is None else Path(runs)


def clear() -> None:
    """Forget this process's loaded runs (the files stay): with ``jax.clear_caches()``."""
    _loaded.clear()


@functools.cache
def _package_hash() -> str:
    """A hash of every file of the installed rlvsim package (code and data)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".pyo"):
            h.update(str(path.relative_to(root)).encode())
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


@functools.cache
def _platform() -> tuple[str, ...]:
    import jaxlib

    device = jax.devices()[0]
    client = device.client
    isa = ""
    if device.platform == "cpu":
        try:
            text = Path("/proc/cpuinfo").read_text()
            isa = next((ln for ln in text.splitlines() if ln.startswith(("flags", "Features"))), "")
        except OSError:
            import platform

            isa = platform.processor() + platform.machine()
    return (
        jax.__version__,
        jaxlib.__version__,
        device.platform,
        str(client.platform_version),
        str(device.device_kind),
        os.environ.get("XLA_FLAGS", ""),
        hashlib.sha256(isa.encode()).hexdigest(),
        f"{sys.version_info.major}.{sys.version_info.minor}",
    )


def _in_rlvsim(obj: Any) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return module == "rlvsim" or module.startswith("rlvsim.")


def _canonical(x: Any) -> Any:
    """``x`` (a static field's value) written out in full as nested tuples of strings; an
    ``_Unkeyable`` for anything whose trace could depend on more than what is written."""
    if x is None or isinstance(x, (bool, int, float, str, bytes, complex)):
        return (type(x).__name__, repr(x))
    if isinstance(x, enum.Enum):
        return ("enum", type(x).__module__, type(x).__qualname__, repr(x.value))
    if isinstance(x, (tuple, list, frozenset, set)):
        items = [_canonical(v) for v in x]
        if isinstance(x, (set, frozenset)):
            items.sort()
        return (type(x).__name__, tuple(items))
    if isinstance(x, dict):
        return ("dict", tuple(sorted((_canonical(k), _canonical(v)) for k, v in x.items())))
    if isinstance(x, (np.ndarray, np.generic, jax.Array)):
        a = np.asarray(x)
        if a.dtype == object:
            raise _Unkeyable("an object array")
        return ("array", str(a.dtype), a.shape, hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest())
    if isinstance(x, np.dtype):
        return ("dtype", str(x))
    if isinstance(x, type):
        if _in_rlvsim(x) or x.__module__ in ("builtins", "numpy"):
            return ("type", x.__module__, x.__qualname__)
        raise _Unkeyable(f"the class {x.__module__}.{x.__qualname__}")
    if isinstance(x, functools.partial):
        return ("partial", _canonical(x.func), _canonical(x.args), _canonical(x.keywords))
    if isinstance(x, (types.FunctionType, types.BuiltinFunctionType, types.MethodType)):
        qualname = getattr(x, "__qualname__", "")
        if not _in_rlvsim(x) or "<" in qualname:  # a user's function, a lambda, a closure
            raise _Unkeyable(f"the function {getattr(x, '__module__', '?')}.{qualname}")
        bound = getattr(x, "__self__", None)
        return ("function", x.__module__, qualname, _canonical(bound) if isinstance(x, types.MethodType) else None)
    if not _in_rlvsim(type(x)):
        raise _Unkeyable(f"a {type(x).__module__}.{type(x).__qualname__}")
    if dataclasses.is_dataclass(x):
        fields = tuple((f.name, _canonical(getattr(x, f.name))) for f in dataclasses.fields(x))
    else:
        fields = tuple(sorted((k, _canonical(v)) for k, v in vars(x).items()))
    return ("object", type(x).__module__, type(x).__qualname__, fields)


def _treedef(t: Any) -> Any:
    data = t.node_data()
    children = tuple(_treedef(c) for c in t.children())
    if data is None:  # a leaf
        return ("*",)
    kind, aux = data
    return (_canonical(kind), _canonical(aux), children)


def _leaf(x: Any) -> Any:
    if isinstance(x, (bool, int, float, complex)):  # a Python number: a weakly typed scalar
        return ("py", type(x).__name__)
    aval = jax.typeof(x) if isinstance(x, jax.Array) else jax.typeof(np.asarray(x))
    return (str(aval.dtype), tuple(aval.shape), bool(getattr(aval, "weak_type", False)))


def _trace_context() -> Any:
    from jax._src import config

    return tuple(
        _canonical(v) if v is None or isinstance(v, (bool, int, float, str, enum.Enum, tuple)) else type(v).__qualname__
        for v in config.trace_context()
    )


def key(fn: Callable[..., Any], arg: Any) -> str | None:
    """The cache key of ``fn(arg)``, or None where it cannot be made (``_canonical``)."""
    try:
        leaves, tree = jax.tree_util.tree_flatten(arg)
        parts = (
            FORMAT,
            fn.__module__,
            fn.__qualname__,
            _package_hash(),
            _platform(),
            _trace_context(),
            _treedef(tree),
            tuple(_leaf(v) for v in leaves),
        )
    except _Unkeyable:
        return None
    except Exception:  # a static field that cannot be written out another way (slots, cycles): not keyed
        return None
    return hashlib.sha256(repr(parts).encode()).hexdigest()


def compiled(fn: Callable[..., Any], arg: Any) -> Any | None:
    """``jax.jit(fn)`` compiled for ``arg``: from this process's table, from the run cache's
    file, or compiled now and stored there. None while the cache is off or ``arg`` is
    unkeyable (then the caller runs ``jax.jit(fn)`` as usual)."""
    where = folder()
    off = jax.config.jax_disable_jit or not jax.config.jax_enable_x64  # type: ignore[attr-defined]
    if where is None or off:
        return None
    k = key(fn, arg)
    if k is None:
        counts["refused"] += 1
        return None
    if k in _loaded:
        _loaded.move_to_end(k)
        return _loaded[k]
    from jax.experimental.serialize_executable import deserialize_and_load, serialize

    path = where / f"{k}.bin"
    in_tree = jax.tree_util.tree_structure(((arg,), {}))
    if path.is_file():
        try:
            with path.open("rb") as f:
                fmt, payload, out_tree = pickle.load(f)
            if fmt != FORMAT:
                raise ValueError(f"format {fmt}")
            exe = deserialize_and_load(payload, in_tree, out_tree)
            counts["loaded"] += 1
            return _keep(k, exe)
        except Exception:  # a damaged or foreign entry: compile again, below
            counts["failed"] += 1
            path.unlink(missing_ok=True)
    exe, fresh = _compile_fresh(fn, arg)
    _keep(k, exe)
    counts["compiled"] += 1
    if not fresh:
        return exe
    try:
        payload, _, out_tree = serialize(exe)
        where.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=where, prefix=".tmp-", suffix=".bin")
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump((FORMAT, payload, out_tree), f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)  # whole or not at all, for a process reading it meanwhile
        finally:
            Path(tmp).unlink(missing_ok=True)
    except _NOT_STORABLE as exc:
        # the run flies all the same, and is compiled again by the next process; said once
        counts["unstored"] += 1
        if counts["unstored"] == 1:
            warnings.warn(f"rlvsim's run cache could not store a compiled run in {where}: {exc}", stacklevel=3)
    return exe


#: why a compiled run may not be storable: the folder (read-only, a file in its place, a
#: full disk: ``OSError``); JAX's ``serialize`` refusing the executable (``ValueError``: a
#: compilation without serialization support or with a mutable array closed over;
#: ``NotImplementedError``: JAX's own for a program with constant arguments); its tree not
#: picklable (``pickle.PicklingError``, ``TypeError``)
_NOT_STORABLE = (OSError, ValueError, NotImplementedError, pickle.PicklingError, TypeError)


def _keep(k: str, exe: Any) -> Any:
    _loaded[k] = exe
    while len(_loaded) > KEEP:
        _loaded.popitem(last=False)
    return exe


_hits: list[int] = []
_listening: list[bool] = [False]


def _count_hits(event: str, **kw: str | int) -> None:
    if _listening[0] and event == "/jax/compilation_cache/cache_hits":
        _hits.append(1)


jax.monitoring.register_event_listener(_count_hits)


def _compile_fresh(fn: Callable[..., Any], arg: Any) -> tuple[Any, bool]:
    """``jax.jit(fn)`` compiled for ``arg`` by XLA, not loaded from JAX's persistent cache,
    and whether it was. An executable loaded from that cache serializes without some of
    its kernels on XLA:CPU (jax 0.10.2: the file loads, and the run fails with "Function
    ... not found"), so only a fresh one is stored. JAX reads whether its cache is in use
    once per process; that reading is set aside for this one compilation."""
    lowered = jax.jit(fn).lower(arg)
    cc: Any
    try:
        from jax._src import compilation_cache as cc

        saved = (cc._cache_checked, cc._cache_used)
    except (ImportError, AttributeError):  # another JAX: a hit below is then not stored
        cc, saved = None, None
    _hits.clear()
    _listening[0] = True
    try:
        if cc is not None:
            with cc._cache_initialized_mutex:
                cc._cache_checked, cc._cache_used = True, False
        exe = lowered.compile()
    finally:
        _listening[0] = False
        if cc is not None and saved is not None:
            with cc._cache_initialized_mutex:
                cc._cache_checked, cc._cache_used = saved
    return exe, not _hits

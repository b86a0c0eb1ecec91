"""Controllers by name: the entry-point group ``rlvsim.controllers``, or a file.

Every installed package may register controllers in its metadata::

    [project.entry-points."rlvsim.controllers"]
    mine = "my_package.my_module:MyController"

rlvsim registers its own the same way (pyproject.toml). In a source tree whose
metadata is stale, a module of ``rlvsim.control`` that defines ``CONTROLLER`` is found
as well. ``resolve("path/to/file.py:ClassName")`` loads a user's controller from a
file without installing anything.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from functools import lru_cache
from importlib.metadata import entry_points
from pathlib import Path

import rlvsim.control as _pkg
from rlvsim.config import InputError, _is_file

GROUP = "rlvsim.controllers"


def _name_of(cls, fallback: str) -> str:
    name = getattr(cls, "name", None)
    return name if isinstance(name, str) else fallback


@lru_cache(maxsize=1)
def controllers() -> dict[str, type | _Broken]:
    """Every registered controller class by name (CAFHC first, then alphabetical; a plug-in
    whose module failed to import stands as a ``_Broken``, reported when it is selected)."""
    found: dict[str, type | _Broken] = {}
    for info in sorted(pkgutil.iter_modules(_pkg.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{_pkg.__name__}.{info.name}")
        cls = getattr(module, "CONTROLLER", None)
        if cls is not None:
            found[_name_of(cls, info.name)] = cls
    for ep in entry_points(group=GROUP):
        if ep.name in found:
            continue
        try:
            found[ep.name] = ep.load()
        except Exception as exc:  # a broken third-party plug-in must not break rlvsim
            found.setdefault(f"{ep.name}", _Broken(ep.name, ep.value, exc))
    return dict(sorted(found.items(), key=lambda kv: (kv[0] != "cafhc", kv[0] != "afhc", kv[0])))


class _Broken:
    """A registered controller whose module failed to import (reported when selected)."""

    def __init__(self, name, target, exc):
        self.name, self.target, self.exc = name, target, exc


def controller_names() -> tuple[str, ...]:
    """``none`` (open loop) and every registered controller."""
    return ("none", *controllers())


def labelled(label: str, params) -> str:
    """The controller a label flies: ``NAME@TAG`` given in ``params`` (a tuned section
    beside the shipped gains, as ``rlvsim evaluate`` and ``rlvsim compare`` label it)
    flies ``NAME``; any other label is the controller itself."""
    return label.rsplit("@", 1)[0] if label in params else label


def is_file_spec(spec: str) -> bool:
    return ":" in spec and spec.rsplit(":", 1)[0].endswith(".py")


def _from_file(spec: str) -> type:
    path_text, cls_name = spec.rsplit(":", 1)
    path = Path(path_text)
    if not _is_file(path):  # also a name the system refuses (too long, NUL)
        raise InputError(f"--controller: {path_text}: no such file (expected path/to/file.py:ClassName)")
    mod_name = f"rlvsim_user_controller_{abs(hash(str(path.resolve())))}"
    module_spec = importlib.util.spec_from_file_location(mod_name, path)
    if module_spec is None or module_spec.loader is None:
        raise InputError(f"--controller: {path_text}: not a Python module (expected path/to/file.py:ClassName)")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[mod_name] = module  # dataclasses and pickling look the module up by name
    try:
        module_spec.loader.exec_module(module)
    except Exception as exc:
        sys.modules.pop(mod_name, None)
        raise InputError(
            f"--controller: {path_text}: the file could not be imported: {type(exc).__name__}: {exc}"
        ) from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(n for n, v in vars(module).items() if isinstance(v, type) and hasattr(v, "step"))
        raise InputError(
            f"--controller: {path_text}: no class {cls_name!r}; controller classes there: {', '.join(found) or 'none'}"
        )
    return cls


def resolve(spec: str | type) -> type:
    """The controller class for a registered name, ``path/to/file.py:ClassName``, or a
    class itself (one defined in a script or a notebook)."""
    cls: type | _Broken
    if isinstance(spec, type):
        cls = spec
        spec = getattr(cls, "name", None) or cls.__name__
    elif not isinstance(spec, str):
        raise InputError(
            f"controller: {spec!r} is not a controller; allowed: a registered name ({', '.join(controller_names())}), "
            "path/to/file.py:ClassName, or a controller class"
        )
    elif is_file_spec(spec):
        cls = _from_file(spec)
    else:
        known = controllers()
        if spec not in known:
            raise InputError(
                f"controller: unknown controller {spec!r}; allowed: {', '.join(controller_names())}, "
                "or path/to/file.py:ClassName"
            )
        cls = known[spec]
        if isinstance(cls, _Broken):
            raise InputError(
                f"controller: {spec!r} is registered as {cls.target!r}, which failed to import: "
                f"{type(cls.exc).__name__}: {cls.exc}"
            )
    missing = [a for a in ("build", "init", "step") if not callable(getattr(cls, a, None))]
    if missing:
        raise InputError(
            f"controller: {spec!r} does not implement the controller interface "
            f"(missing {', '.join(missing)}; see docs/controllers.md)"
        )
    return cls

"""JAX's persistent compilation cache, on for rlvsim's commands and campaign workers.

Compiling a closed-loop run takes seconds; the cache keeps the compiled programs on
disk so that a later process loads them instead. Location: ``$RLVSIM_CACHE_DIR``,
default ``~/.cache/rlvsim/jax``; ``RLVSIM_CACHE_DIR=""`` turns it off. Importing
``rlvsim`` as a library does not turn it on (it changes JAX's global configuration);
call ``enable_compilation_cache()`` to do so. With it, by default, compiled runs are kept
whole in ``RUNS_SUBDIR`` there (``rlvsim.sim.executables``): a new process then skips
tracing a run as well as compiling it.
"""

from __future__ import annotations

import os
from pathlib import Path

_enabled: str | None = None
_runs: str | None = None  # the folder of compiled runs (sim.executables); None: off
#: the compiled runs' folder, under the compilation cache's
RUNS_SUBDIR = "rlvsim-runs"


def cache_dir() -> str | None:
    value = os.environ.get("RLVSIM_CACHE_DIR")
    if value is None:
        return str(Path.home() / ".cache" / "rlvsim" / "jax")
    return value or None


def enable_compilation_cache(runs: bool = True) -> str | None:
    """Point JAX's persistent compilation cache at ``cache_dir()``; returns it (None: off).
    ``runs``: also keep compiled runs whole (``rlvsim.sim.executables``, in ``RUNS_SUBDIR``
    there), so that a new process neither traces nor compiles a run it has flown before."""
    global _enabled, _runs
    path = cache_dir()
    if path is None:
        return None
    if path != _enabled:
        import jax

        Path(path).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        _enabled = path
    _runs = str(Path(path) / RUNS_SUBDIR) if runs else None
    return path


def runs_folder() -> str | None:
    """The folder of the compiled runs (``rlvsim.sim.executables``), None while that is off."""
    return _runs

"""JAX's persistent compilation cache, on for rlvsim's commands and campaign workers.

Compiling a closed-loop run takes seconds; the cache keeps the compiled programs on
disk so that a later process loads them instead. Location: ``$RLVSIM_CACHE_DIR``,
default ``~/.cache/rlvsim/jax``; ``RLVSIM_CACHE_DIR=""`` turns it off. Importing
``rlvsim`` as a library does not turn it on (it changes JAX's global configuration);
call ``enable_compilation_cache()`` to do so.
"""

from __future__ import annotations

import os
from pathlib import Path

_enabled: str | None = None


def cache_dir() -> str | None:
    value = os.environ.get("RLVSIM_CACHE_DIR")
    if value is None:
        return str(Path.home() / ".cache" / "rlvsim" / "jax")
    return value or None


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent compilation cache at ``cache_dir()``; returns it (None: off)."""
    global _enabled
    path = cache_dir()
    if path is None or path == _enabled:
        return path
    import jax

    Path(path).mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _enabled = path
    return path

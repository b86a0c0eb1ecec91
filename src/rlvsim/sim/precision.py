"""The arithmetic a run is flown in: ``float64`` (the default) or ``float32``.

rlvsim runs JAX with 64-bit types enabled. A ``float32`` run is the same program traced
and compiled under ``jax.enable_x64(False)``: every array of its inputs is cast to 32 bits
(``to_run``), and every constant and every intermediate of the traced code is then 32-bit
too, with no second implementation of anything. Its records are widened back to float64
on the host (``to_host``), so that the metrics and the files downstream are computed
alike for both; the difference is the flight's arithmetic alone.

The random numbers of the non-ideal components (``rlvsim.realism``) are drawn in the run's
precision: a ``float32`` flight at the ``flight`` level has other noise samples than the
``float64`` one, with the same statistics. Its accuracy against float64 is measured in
docs/precision.md.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from typing import Any

import jax
import numpy as np

from rlvsim.scenario.schema import PRECISIONS

__all__ = ["PRECISIONS", "arithmetic", "to_run", "to_host"]
_depth = 0  # float32 contexts entered, nested


@contextlib.contextmanager
def arithmetic(precision: str) -> Iterator[None]:
    """The context a run of ``precision`` is traced, compiled and flown in."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r}; allowed: {', '.join(PRECISIONS)}")
    global _depth
    if precision == "float64" or _depth:
        yield
        return
    with jax.enable_x64(False), warnings.catch_warnings():
        # NumPy float64 constants of the code (tables, physical constants) become 32-bit
        # here: that is the float32 mode, and JAX's warning about it says nothing more
        warnings.filterwarnings("ignore", message="Explicitly requested dtype float64", category=UserWarning)
        # JAX keeps traces and converted constants across enable_x64 contexts: a float32
        # trace would reuse a float64 one's (and the reverse after it). Its caches are
        # cleared on the way in and out (a process that mixes precisions compiles again;
        # the persistent compilation cache keeps that short).
        jax.clear_caches()
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
            jax.clear_caches()


def _narrow(a: Any) -> Any:
    if isinstance(a, (np.ndarray, np.generic, jax.Array)):
        if a.dtype == np.float64:
            return np.asarray(a, dtype=np.float32)
        if a.dtype == np.int64:
            return np.asarray(a, dtype=np.int32)
    return a


def to_run(tree: Any, precision: str) -> Any:
    """``tree``'s arrays in the run's precision: float64 to float32 and int64 to int32 for a
    ``float32`` run (Python numbers stay: JAX types them weakly); unchanged for ``float64``."""
    if precision == "float64":
        return tree
    return jax.tree_util.tree_map(_narrow, tree)


def _widen(a: Any) -> Any:
    a = np.asarray(a)
    if a.dtype == np.float32:
        return a.astype(np.float64)
    if a.dtype == np.int32:
        return a.astype(np.int64)
    return a


def to_host(tree: Any) -> Any:
    """``tree``'s arrays on the host as NumPy arrays, 32-bit ones widened to 64 bits."""
    return jax.tree_util.tree_map(_widen, jax.device_get(tree))

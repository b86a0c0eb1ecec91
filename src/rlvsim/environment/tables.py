"""Table look-up for the engine: segment search and linear interpolation.

``jnp.searchsorted`` and ``jnp.interp`` search with a ``while`` loop; inside the
simulation loop, and above all under ``vmap``, each such loop costs far more than
its arithmetic. Engine tables are short (at most ~100 knots), so the segment is
found here by comparing against every knot and counting: elementwise work that
fuses with its neighbours. Same results as ``numpy.searchsorted`` and
``numpy.interp`` (tests/test_tables.py).
"""

from __future__ import annotations

import jax.numpy as jnp


def segment_index(x, knots):
    """Index ``i`` of the segment ``knots[i] <= x < knots[i+1]``, clipped to
    ``[0, len(knots) - 2]`` (so below the first knot 0, above the last the last
    segment). ``knots`` strictly increasing, at least two of them."""
    knots = jnp.asarray(knots)
    inner = knots[1:-1]
    return jnp.sum(jnp.asarray(x)[..., None] >= inner, axis=-1)


def interp(x, xp, fp):
    """Linear interpolation of ``fp`` (..., n) over knots ``xp`` (n,) at scalar ``x``,
    held constant beyond the end knots (as ``numpy.interp``). ``fp`` may carry
    leading axes (several columns interpolated at once, sharing one search)."""
    xp = jnp.asarray(xp)
    fp = jnp.asarray(fp)
    if xp.shape[0] == 1:
        return fp[..., 0] + 0.0 * x
    i = segment_index(x, xp)
    x0, x1 = xp[i], xp[i + 1]
    w = jnp.clip((x - x0) / (x1 - x0), 0.0, 1.0)
    return fp[..., i] + w * (fp[..., i + 1] - fp[..., i])

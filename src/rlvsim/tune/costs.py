"""Tuning costs: the workbench's standard metrics of a run, in JAX, and their weighted sum.

The metrics are those of ``rlvsim.analysis.standard_metrics`` (docs/metrics.md), with the
same definitions and window rules, written in JAX so that a cost is differentiable
through the whole run: ``tests/test_tune.py`` checks them equal to the NumPy functions
on recorded runs. A run's record times are known before it flies (``t0 + k h``, ``h`` the
output interval), so the window ``[t_start, t_end]`` is turned into fixed weights on the
host (``Window``); the traced part is a weighted sum of the signals.

- **error metrics** (ISE, ITAE): the error is the piecewise-linear interpolant of its
  samples, the window's ends are added as points, and the trapezoidal rule is applied to
  ``e^2`` and ``(t - t_start) |e|``.
- **held-command metrics** (effort): sample ``k`` of the commanded deflection owns
  ``[t_k, t_{k+1})``; ``int u^2 dt`` is exact for the zero-order-held command.
- **total variation**: ``sum |u_{k+1} - u_k|`` over the jumps at ``t_{k+1}`` in
  ``(t_start, t_end]``.
- **constraint penalties** (not workbench metrics: the time at a limit is an indicator,
  whose gradient is zero almost everywhere): ``int max(|u| - L, 0)^2 dt`` for the
  commanded deflection beyond its position limit ``L``, and the same for the commanded
  rate beyond the rate limit. They are zero inside the limits and grow smoothly outside.

Units at the edges, as in the workbench: errors and deflections in degrees, so ISE is in
deg^2 s, ITAE in deg s^2, effort in deg^2 s, total variation in deg. Each metric is
summed over the three channels (roll, pitch, yaw) and their paired surfaces.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp
import numpy as np

R2D = 180.0 / math.pi

#: the terms a cost may weigh, with their units (degrees at the edges)
TERMS = {
    "ise": "deg^2 s",
    "itae": "deg s^2",
    "effort": "deg^2 s",
    "total_variation": "deg",
    "limit_excess": "deg^2 s",
    "rate_excess": "deg^2 s / s^2",
}


def _slack(*values: float) -> float:
    return 1e-9 * max([1.0] + [abs(float(v)) for v in values])


@dataclasses.dataclass(frozen=True)
class Window:
    """The fixed weights of a window ``[a, b]`` on the record times ``t`` (s, increasing):
    the window's points (``a``, the samples strictly inside, ``b``) as linear combinations
    of the samples (``lo``, ``hi``, ``w_lo``: point ``j`` is ``(1 - w) x[lo] + w x[hi]``),
    their trapezoid weights ``c`` and times ``tw``; the held weights ``held`` (the part of
    ``[t_k, t_{k+1})`` inside the window, per sample but the last); the jumps counted by
    the total variation (``jumps``: those at ``t_{k+1}`` in ``(a, b]``)."""

    a: float
    b: float
    tw: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    w: np.ndarray
    c: np.ndarray
    held: np.ndarray
    jumps: np.ndarray
    dt: np.ndarray

    @classmethod
    def of(cls, t: np.ndarray, t_start: float | None = None, t_end: float | None = None) -> Window:
        t = np.asarray(t, dtype=float)
        a = float(t[0]) if t_start is None else float(t_start)
        b = float(t[-1]) if t_end is None else float(t_end)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("Window: the record times must be a 1-D increasing array of at least two")
        if not (a >= t[0] - _slack(t[0], a) and b <= t[-1] + _slack(t[-1], b) and b > a):
            raise ValueError(f"Window: [{a}, {b}] s is not inside the record [{t[0]}, {t[-1]}] s")
        inside = np.flatnonzero((t > a) & (t < b))
        tw = np.concatenate([[a], t[inside], [b]])

        def interp(x: float) -> tuple[int, int, float]:
            k = int(np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2))
            return k, k + 1, float(np.clip((x - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0))

        (la, ha, wa), (lb, hb, wb) = interp(a), interp(b)
        lo = np.concatenate([[la], inside, [lb]]).astype(int)
        hi = np.concatenate([[ha], inside, [hb]]).astype(int)
        w = np.concatenate([[wa], np.zeros(inside.size), [wb]])
        d = np.diff(tw)
        c = 0.5 * (np.concatenate([[0.0], d]) + np.concatenate([d, [0.0]]))
        held = np.clip(np.minimum(t[1:], b) - np.maximum(t[:-1], a), 0.0, None)
        jumps = ((t[1:] > a + _slack(a)) & (t[1:] <= b + _slack(b))).astype(float)
        return cls(a, b, tw, lo, hi, w, c, held, jumps, np.diff(t))

    def points(self, x: Any) -> Any:
        """The window's points of the samples ``x`` (time first, any trailing axes)."""
        w = jnp.asarray(self.w).reshape((-1,) + (1,) * (jnp.ndim(x) - 1))
        return (1.0 - w) * x[self.lo] + w * x[self.hi]

    def trapezoid(self, f: Any) -> Any:
        """``int f dt`` over the window, ``f`` given at its points (time first); summed
        over the trailing axes."""
        return jnp.sum(jnp.tensordot(jnp.asarray(self.c), f, axes=(0, 0)))

    def held_integral(self, f: Any) -> Any:
        """``int f dt`` of a held signal given at the samples (the last owns nothing)."""
        held = jnp.asarray(self.held)
        owned = jnp.where((held > 0).reshape((-1,) + (1,) * (jnp.ndim(f) - 1)), f[:-1], 0.0)
        return jnp.sum(jnp.tensordot(held, owned, axes=(0, 0)))


def ise(win: Window, e_deg: Any) -> Any:
    """``int e^2 dt`` (deg^2 s), summed over the channels."""
    x = win.points(e_deg)
    return win.trapezoid(x * x)


def itae(win: Window, e_deg: Any) -> Any:
    """``int (t - t_start) |e| dt`` (deg s^2), summed over the channels."""
    x = win.points(e_deg)
    since = jnp.asarray(win.tw - win.a).reshape((-1,) + (1,) * (jnp.ndim(x) - 1))
    return win.trapezoid(since * jnp.abs(x))


def effort(win: Window, u_deg: Any) -> Any:
    """``int u^2 dt`` of the held command (deg^2 s), summed over the surfaces."""
    return win.held_integral(u_deg * u_deg)


def total_variation(win: Window, u_deg: Any) -> Any:
    """``sum |u_{k+1} - u_k|`` over the window's jumps (deg), summed over the surfaces."""
    du = jnp.abs(u_deg[1:] - u_deg[:-1])
    return jnp.sum(jnp.tensordot(jnp.asarray(win.jumps), du, axes=(0, 0)))


def limit_excess(win: Window, u_deg: Any, limit_deg: Any) -> Any:
    """``int max(|u| - L, 0)^2 dt`` of the held command beyond its position limit ``L``
    (per surface, deg): zero inside the limits."""
    over = jnp.maximum(jnp.abs(u_deg) - jnp.asarray(limit_deg), 0.0)
    return win.held_integral(over * over)


def rate_excess(win: Window, u_deg: Any, rate_limit_deg: Any) -> Any:
    """``int max(|r| - R, 0)^2 dt`` of the commanded rate ``r = (u_{k+1} - u_k) / (t_{k+1} -
    t_k)`` beyond the rate limit ``R`` (per surface, deg/s), held over ``[t_k, t_{k+1})``."""
    dt = jnp.asarray(win.dt).reshape((-1,) + (1,) * (jnp.ndim(u_deg) - 1))
    r = (u_deg[1:] - u_deg[:-1]) / dt
    over = jnp.maximum(jnp.abs(r) - jnp.asarray(rate_limit_deg), 0.0)
    held = jnp.asarray(win.held)
    return jnp.sum(jnp.tensordot(held, over * over, axes=(0, 0)))


@dataclasses.dataclass(frozen=True)
class CostWeights:
    """The weight of each term (``TERMS``; per unit of the term) in a run's cost."""

    ise: float = 1.0
    itae: float = 0.0
    effort: float = 0.0
    total_variation: float = 0.0
    limit_excess: float = 1.0
    rate_excess: float = 1e-3

    @classmethod
    def of(cls, weights: Mapping[str, float] | None) -> CostWeights:
        if weights is None:
            return cls()
        unknown = sorted(set(weights) - set(TERMS))
        if unknown:
            raise ValueError(f"cost weights: unknown term(s) {unknown}; allowed: {', '.join(TERMS)}")
        bad = {k: v for k, v in weights.items() if not (math.isfinite(float(v)) and float(v) >= 0)}
        if bad:
            raise ValueError(f"cost weights: {bad}: each weight must be a finite number >= 0")
        return cls(**{k: float(v) for k, v in weights.items()})


def run_terms(win: Window, error: Any, command: Any, limit: Any, rate_limit: Any) -> dict[str, Any]:
    """Every term of one run's cost from its records in SI (the tracking error in rad, the
    commanded deflection in rad, time first; the limits in rad and rad/s)."""
    e, u = error * R2D, command * R2D
    return {
        "ise": ise(win, e),
        "itae": itae(win, e),
        "effort": effort(win, u),
        "total_variation": total_variation(win, u),
        "limit_excess": limit_excess(win, u, jnp.asarray(limit) * R2D),
        "rate_excess": rate_excess(win, u, jnp.asarray(rate_limit) * R2D),
    }


def weighted(terms: Mapping[str, Any], weights: CostWeights) -> Any:
    """``sum_k w_k term_k`` over the terms with a weight above zero."""
    total: Any = 0.0
    for name in TERMS:
        w = getattr(weights, name)
        if w > 0:
            total = total + w * terms[name]
    return total

"""Pieces shared by the adaptive fuzzy H-infinity controllers (CAFHC, AFHC).

Per channel i (roll, pitch, yaw): the error ``e_i = y_di - y_i`` (rad), the error
vector ``E_i = (e_i, de_i/dt)``, ``K_i E_i = k_i2 e_i + k_i1 de_i/dt`` and
``s_i = E_i^T P_i B_i`` (NOTES.md item 11; ``A_i = [0 1; -k_i2 -k_i1]``).
"""

from __future__ import annotations

import jax.numpy as jnp

from rlvsim._pytree import pytree_dataclass
from rlvsim.linalg3 import regularised_solve  # noqa: F401  (re-exported: used by the controllers)


@pytree_dataclass
class SineCommand:
    """``y_d = offset + amplitude sin(frequency t + phase)`` per channel (rad, rad/s)."""

    offset: jnp.ndarray
    amplitude: jnp.ndarray
    frequency: jnp.ndarray
    phase: jnp.ndarray


def command(c: SineCommand, t):
    """Command, its first and second derivatives (exact), each (3,) rad, rad/s, rad/s^2."""
    arg = c.frequency * t + c.phase
    y = c.offset + c.amplitude * jnp.sin(arg)
    yd = c.amplitude * c.frequency * jnp.cos(arg)
    ydd = -c.amplitude * c.frequency**2 * jnp.sin(arg)
    return y, yd, ydd


def sgn(z, boundary_layer):
    """``sign(z)`` (the paper) or, with a boundary layer ``> 0``, ``sat(z / boundary_layer)``."""
    bl = jnp.asarray(boundary_layer)
    return jnp.where(bl > 0.0, jnp.clip(z / jnp.where(bl > 0.0, bl, 1.0), -1.0, 1.0), jnp.sign(z))


def blend_weight(norm_x, R0, Rx):
    """Continuous blend of eq. (62) (NOTES.md item 13): 0 in Omega0, 1 outside Omega."""
    return jnp.clip((norm_x - R0) / (Rx - R0), 0.0, 1.0)


def fuzzy_estimate(theta, xi):
    """``theta @ xi`` over the rule axis (last): the FLS output ``theta^T xi`` (eq. 22).

    A dot product (not a fused multiply-and-sum): under ``vmap`` it becomes one batched
    matrix-vector kernel, several times faster than XLA's reduction loop on a CPU."""
    return jnp.einsum("...w,w->...", theta, xi)


@pytree_dataclass
class AdaptiveParameters:
    """Adaptive fuzzy parameters ``theta = held + step (x) xi`` (eq. 37, 39).

    The latest explicit-Euler step ``dt * rate_coefficient (x) xi`` is kept as its two
    small factors and added at the next sample, where ``theta`` is needed anyway. The
    numbers are those of ``theta + dt theta'``; the point is speed: the factors come
    out of the loop's carry, so XLA updates ``theta`` in one pass instead of fusing
    the whole computation of the coefficient (commands, model, solves) into a loop
    over every element of ``theta``.
    """

    held: jnp.ndarray  # (..., W)
    step: jnp.ndarray  # (...)
    xi: jnp.ndarray  # (W,)

    @property
    def value(self):
        return self.held + self.step[..., None] * self.xi


def adaptive_zeros(shape: tuple[int, ...], n_rules: int) -> AdaptiveParameters:
    return AdaptiveParameters(held=jnp.zeros(shape + (n_rules,)), step=jnp.zeros(shape), xi=jnp.zeros(n_rules))


def adaptive_advance(theta, rate_coefficient, xi, dt) -> AdaptiveParameters:
    """The Euler step of ``theta' = rate_coefficient (x) xi`` from ``theta`` (an array: the
    current value)."""
    return AdaptiveParameters(held=theta, step=dt * rate_coefficient, xi=xi)

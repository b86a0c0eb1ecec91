"""Fixed-step integration of the plant: classical Runge-Kutta 4.

The input is held over the step (zero-order hold). After each step the attitude
quaternion is renormalised and ideal actuators take their discrete update.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from rlvsim._pytree import replace, tree_where
from rlvsim.dynamics.outputs import FlightOutputs
from rlvsim.dynamics.rigid_body import PlantInput, PlantParams, PlantState, actuator_update, evaluate

#: the integrator's name, as results record it
NAME = "rk4"


def _axpy(a, dx, x):
    return jax.tree_util.tree_map(lambda xi, di: xi + a * di, x, dx)


#: the plant's evaluation under ``jax.checkpoint``. Reverse mode (``jax.grad`` through a
#: run) then keeps each call's inputs and recomputes its inside when it needs it, instead
#: of storing every intermediate value of every call (for RK4's stages, stacked four deep
#: in the stages' loop) and reading them back: with the controller's step checkpointed
#: too (``closed_loop._measure_and_command``) the gradient's program is a quarter smaller,
#: and it compiles and runs faster (docs/benchmarks.md, "Gradient against horizon"). A run
#: without differentiation, and forward mode, compile the same instructions as with the
#: plain ``evaluate``.
evaluate_remat = jax.checkpoint(evaluate, prevent_cse=False)

#: the stages' offsets: stage i evaluates at ``t + c_i dt``, ``x + c_i dt k_(i-1)`` (k_0 at x)
_STAGES = (0.0, 0.5, 0.5, 1.0)


def rk4_step(t: ArrayLike, x: PlantState, u: PlantInput, p: PlantParams, dt: float) -> tuple[PlantState, FlightOutputs]:
    """One RK4 step of ``dt`` s from ``(t, x)``; returns the new state and the outputs at ``t``.

    The four stages are one loop over their offsets, so the plant is traced (and compiled)
    once per step rather than four times. Each stage does the same operations as when
    written out (the first stage's state is ``x`` itself, selected, not ``x + 0 k``), and the
    increment combines them in the classical order. The step is bit-identical to the
    unrolled one where the compiler does not fuse multiply-adds (``XLA_FLAGS=
    --xla_cpu_max_isa=AVX``); with fused multiply-adds (XLA:CPU's default on FMA hardware),
    which pairs are fused follows the program's layout, so the two agree to rounding
    (docs/benchmarks.md)."""
    x = replace(x, deflection=actuator_update(p, t, x.deflection, u.deflection_command, dt))

    def stage(k_prev: PlantState, c: jax.Array) -> tuple[PlantState, tuple[PlantState, FlightOutputs]]:
        xs = tree_where(c == 0.0, x, _axpy(c * dt, k_prev, x))
        k, out = evaluate_remat(t + c * dt, xs, u, p)
        return k, (k, out)

    zero = jax.tree_util.tree_map(jnp.zeros_like, x)
    _, (ks, outs) = jax.lax.scan(stage, zero, jnp.asarray(_STAGES))
    k1, k2, k3, k4 = (jax.tree_util.tree_map(lambda a, i=i: a[i], ks) for i in range(4))
    out = jax.tree_util.tree_map(lambda a: a[0], outs)
    incr = jax.tree_util.tree_map(lambda a, b, c, d: (a + 2.0 * b + 2.0 * c + d) / 6.0, k1, k2, k3, k4)
    x_new = _axpy(dt, incr, x)
    q = x_new.q_BI
    x_new = replace(x_new, q_BI=q / jnp.sqrt(jnp.sum(q * q)))
    return x_new, out

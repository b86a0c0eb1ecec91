"""The methods that minimise a tuning problem's cost, at equal budgets of simulations.

A **simulation** is one evaluation of the problem's flights: every scenario, every run of
its dispersion, forward. A reverse-mode gradient comes with the flight it differentiates
(``jax.value_and_grad``) and counts as one simulation; it costs more wall time than a
forward flight (the adjoint, and the checkpoints' recomputation), which is why every
method's wall time is recorded beside its simulations.

- ``adam`` (optax): one simulation and its gradient per iteration, steps of about
  ``learning_rate`` in the coordinates. At the middle of its range, a step of 0.05
  changes a log-scaled gain by the factor ``exp(0.05 ln(upper / lower) / 4)``: 5 % for
  bounds a factor of 60 apart.
- ``lbfgs`` (optax's L-BFGS direction, a backtracking line search): each trial point of
  the line search is flown with its gradient, one simulation.
- ``slsqp`` (SciPy's SQP with forward differences, the derivative-free reference of GNC
  practice, like ``fmincon``): each difference is a simulation, ``n + 1`` per gradient for
  ``n`` coordinates.
- ``nelder-mead`` (SciPy): the simplex, one simulation per vertex evaluated.

Each method stops when its budget of simulations is spent (a method that would start an
evaluation past the budget is stopped before it) or when it converges, and returns its
history: after every simulation, the cost, the best cost so far, the simulations, the
gradients and the wall time.

Resumption: ``State`` is what a method needs to go on after a kill: the iterate, the best
iterate, the history, and for the optax methods their optimiser state (saved as arrays).
SciPy's methods keep their simplex or quasi-Newton matrix inside one call; resumed, they
start again from their best iterate with the budget that is left.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

METHODS = ("adam", "lbfgs", "slsqp", "nelder-mead")
GRADIENT_METHODS = ("adam", "lbfgs")


class BudgetSpent(Exception):
    """Raised inside a method's evaluation when the budget of simulations is spent."""


@dataclasses.dataclass
class State:
    """A method's progress: ``z`` the current iterate, ``best_z`` and ``best_cost``, the
    ``history`` (one row per simulation), ``elapsed_s`` of earlier segments, the optax
    optimiser's state leaves (``opt_leaves``), ``done`` once the method stopped by itself
    (converged; a method stopped by its budget is not done, and goes on with a larger one)."""

    method: str
    z: list[float]
    best_z: list[float]
    best_cost: float = float("inf")
    history: list[dict[str, float]] = dataclasses.field(default_factory=list)
    elapsed_s: float = 0.0
    done: bool = False
    opt_leaves: list[list[float]] | None = None

    @property
    def simulations(self) -> int:
        return len(self.history)

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(dataclasses.asdict(self)))
        tmp.replace(path)  # atomic: a kill leaves the old state or the new one

    @classmethod
    def load(cls, path: Path) -> State:
        return cls(**json.loads(path.read_text()))


class _Counter:
    """The cost (and its gradient) with every evaluation counted, recorded and checked
    against the budget."""

    def __init__(self, problem: Any, state: State, budget: int, on_simulation: Callable[[State], None] | None):
        self.state, self.budget, self.on_simulation = state, int(budget), on_simulation
        self._cost, self._value_and_grad = problem.compiled
        self._t0 = time.perf_counter()

    def _record(self, z: np.ndarray, cost: float, gradient: bool) -> None:
        s = self.state
        if not np.isfinite(cost):
            cost = float("inf")
        if cost < s.best_cost:
            s.best_cost, s.best_z = float(cost), [float(v) for v in z]
        s.history.append(
            {
                "simulation": len(s.history) + 1,
                "cost": float(cost),
                "best_cost": float(s.best_cost),
                "gradients": float(sum(r.get("gradient", 0.0) for r in s.history) + float(gradient)),
                "gradient": float(gradient),
                "wall_s": s.elapsed_s + time.perf_counter() - self._t0,
            }
        )
        if self.on_simulation is not None:
            self.on_simulation(s)

    def _check(self) -> None:
        if self.state.simulations >= self.budget:
            raise BudgetSpent

    def cost(self, z: Any) -> float:
        self._check()
        zz = np.asarray(z, dtype=float)
        c = float(self._cost(jnp.asarray(zz)))
        self._record(zz, c, False)
        return c

    def value_and_grad(self, z: Any) -> tuple[float, np.ndarray]:
        self._check()
        zz = np.asarray(z, dtype=float)
        v, g = self._value_and_grad(jnp.asarray(zz))
        self._record(zz, float(v), True)
        return float(v), np.asarray(g, dtype=float)


def _adam(counter: _Counter, state: State, learning_rate: float) -> None:
    import optax

    opt = optax.adam(learning_rate)
    z = jnp.asarray(state.z)
    opt_state = opt.init(z)
    if state.opt_leaves is not None:
        treedef = jax.tree_util.tree_structure(opt_state)
        opt_state = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(v) for v in state.opt_leaves])
    update = jax.jit(opt.update)
    while True:
        _, g = counter.value_and_grad(z)
        updates, opt_state = update(jnp.asarray(g), opt_state, z)
        z = optax.apply_updates(z, updates)
        state.z = [float(v) for v in np.asarray(z)]
        state.opt_leaves = [np.asarray(v, dtype=float).tolist() for v in jax.tree_util.tree_leaves(opt_state)]


def _lbfgs(counter: _Counter, state: State) -> None:
    """optax's L-BFGS direction (``scale_by_lbfgs``: the two-loop recursion over the last 10
    steps) with a backtracking line search (Armijo, ``c = 1e-4``, halving) run here, so
    that each trial point, flown with its gradient, is one counted simulation; the accepted
    trial's value and gradient start the next iteration."""
    import optax

    direction = optax.scale_by_lbfgs(memory_size=10)
    z = jnp.asarray(state.z)
    lstate = direction.init(z)
    if state.opt_leaves is not None:
        leaves = jax.tree_util.tree_leaves(lstate)
        lstate = jax.tree_util.tree_unflatten(
            jax.tree_util.tree_structure(lstate),
            [jnp.asarray(v, dtype=leaf.dtype) for v, leaf in zip(state.opt_leaves, leaves, strict=True)],
        )
    update = jax.jit(direction.update)
    v, g = counter.value_and_grad(z)
    while True:
        p, lstate = update(jnp.asarray(g), lstate, z)
        p = np.asarray(p, dtype=float)
        slope = float(np.dot(g, p))
        if not slope > 0:  # not a descent direction: restart from the gradient
            p, slope = g, float(np.dot(g, g))
        if slope <= 1e-300:
            state.done = True  # a stationary point
            return
        alpha = 1.0
        for _ in range(20):
            zt = np.asarray(z) - alpha * p
            vt, gt = counter.value_and_grad(zt)
            if vt <= v - 1e-4 * alpha * slope:
                break
            alpha *= 0.5
        else:
            state.done = True  # no decrease along the direction: converged to rounding
            return
        z, v, g = jnp.asarray(zt), vt, gt
        state.z = [float(x) for x in zt]
        state.opt_leaves = [np.asarray(x).tolist() for x in jax.tree_util.tree_leaves(lstate)]


def _scipy(counter: _Counter, state: State, method: str) -> None:
    from scipy.optimize import minimize

    z0 = np.asarray(state.best_z if state.history else state.z, dtype=float)
    if method == "slsqp":
        minimize(counter.cost, z0, method="SLSQP", jac="2-point", options={"maxiter": 10**6, "ftol": 1e-12})
    else:
        minimize(
            counter.cost,
            z0,
            method="Nelder-Mead",
            options={"maxfev": 10**9, "maxiter": 10**9, "xatol": 1e-8, "fatol": 1e-12},
        )
    state.done = True


def minimise(
    problem: Any,
    method: str,
    budget: int,
    state: State | None = None,
    learning_rate: float = 0.05,
    on_simulation: Callable[[State], None] | None = None,
) -> State:
    """Minimise ``problem.cost`` from ``problem.initial()`` (or from ``state``, to resume)
    with ``method`` until ``budget`` simulations are spent or the method converges."""
    if method not in METHODS:
        raise ValueError(f"tune: method {method!r}; allowed: {', '.join(METHODS)}")
    if state is None:
        z0 = [float(v) for v in problem.initial()]
        state = State(method=method, z=z0, best_z=list(z0))
    if state.done or state.simulations >= budget:
        return state
    counter = _Counter(problem, state, budget, on_simulation)
    t0 = time.perf_counter()
    try:
        if method == "adam":
            _adam(counter, state, learning_rate)
        elif method == "lbfgs":
            _lbfgs(counter, state)
        else:
            _scipy(counter, state, method)
    except BudgetSpent:
        pass  # stopped by the budget, not done: a larger budget goes on from here
    finally:
        state.elapsed_s += time.perf_counter() - t0
    return state

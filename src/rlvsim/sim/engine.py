"""The multi-rate simulation loop, one implementation for jit, vmap and grad.

A run is a sequence of controller samples of period ``dt_sample``. At each sample
the controller measures the plant (``FlightOutputs`` at that instant), updates its
own state and issues a command held over the sample (zero-order hold); the plant
then integrates ``substeps`` RK4 steps of ``dt_sample / substeps``. Every
``save_every`` samples the measurement, the command and the controller's
diagnostics are recorded, and once more at the end time.

The substeps run in a compiled loop (``fori_loop``), so a tiny step costs run time, not
compile time or memory (the size of a run is checked before it starts: ``sim.run``).

A run that becomes invalid (``state_is_valid``) is frozen from that sample on: its
status and failure time are kept in the carry, and later records are flagged
invalid. Nothing raises inside the loop, so one bad member does not stop a batch.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from rlvsim.control.reference import sample as reference_sample
from rlvsim.dynamics.rigid_body import PlantInput, PlantParams, PlantState, evaluate, plant_input, state_is_valid
from rlvsim.sim.integrators import rk4_step


class LoopSpec(NamedTuple):
    """Static layout of a run (hashable): sample period, substeps, counts."""

    dt_sample: float
    substeps: int
    n_blocks: int
    save_every: int

    @property
    def t_final(self) -> float:
        return self.n_blocks * self.save_every * self.dt_sample


class Carry(NamedTuple):
    x: PlantState
    c: Any
    i: jnp.ndarray
    status: jnp.ndarray
    t_fail: jnp.ndarray
    u: PlantInput
    s: Any = None  # sensor state


def _tree_where(cond, a, b):
    return jax.tree_util.tree_map(lambda ai, bi: jnp.where(cond, ai, bi), a, b)


def _measure_and_command(controller, cparams, sensor, sparams, p, carry: Carry, t, rparams=None):
    """Measure, evaluate the reference, run the controller. With a reference, ``info``
    also holds the ``command`` (``ref.y``) and the ``error`` (``ref.y`` minus the
    measured attitude), recorded by the simulation for every controller."""
    _, meas = evaluate(t, carry.x, carry.u, p)
    s_new, seen = (carry.s, meas) if sensor is None else sensor.measure(sparams, carry.s, meas)
    ref = None if rparams is None else reference_sample(rparams, t)
    c_new, u, info = controller.step(cparams, carry.c, t, seen, ref)
    if ref is not None:
        info = {**info, "command": ref.y, "error": ref.y - jnp.stack([seen.roll, seen.pitch, seen.yaw])}
    return meas, c_new, u, info, s_new


def _substeps(p, spec: LoopSpec, t, x, u):
    """``spec.substeps`` RK4 steps from ``(t, x)`` under the held input ``u``: one step
    inline, more in a compiled loop (``fori_loop``: the program's size does not grow with
    the number of substeps)."""
    dt = spec.dt_sample / spec.substeps
    if spec.substeps == 1:
        return rk4_step(t, x, u, p, dt)[0]
    return jax.lax.fori_loop(0, spec.substeps, lambda k, xk: rk4_step(t + k * dt, xk, u, p, dt)[0], x)


def ground_altitude(p, x0, t0):
    """The altitude (m) below which a run has hit the ground: 0 m for a run that starts at
    or above sea level (to within 1 m), else none (-inf; it may fly down to the
    atmosphere model's floor). See sim.status."""
    _, out0 = evaluate(t0, x0, plant_input(), p)
    return jnp.where(out0.altitude >= -1.0, 0.0, -jnp.inf)


def _sample(controller, cparams, sensor, sparams, p, spec: LoopSpec, t0, carry: Carry, record: bool, ground,
            rparams=None):
    t = t0 + carry.i * spec.dt_sample
    meas, c_new, u, info, s_new = _measure_and_command(controller, cparams, sensor, sparams, p, carry, t,
                                                       rparams)
    x_new = _substeps(p, spec, t, carry.x, u)
    code = state_is_valid(carry.x, meas, ground)
    newly = (carry.status == 0) & (code != 0)
    status = jnp.where(newly, code, carry.status)
    t_fail = jnp.where(newly, t, carry.t_fail)
    ok = status == 0
    new = Carry(x=_tree_where(ok, x_new, carry.x), c=_tree_where(ok, c_new, carry.c), i=carry.i + 1,
                status=status, t_fail=t_fail, u=_tree_where(ok, u, carry.u), s=_tree_where(ok, s_new, carry.s))
    rec = (t, meas, u, info, ok) if record else None
    return new, rec


@partial(jax.jit, static_argnames=("controller", "sensor", "spec"))
def run_loop(p: PlantParams, x0: PlantState, controller, cparams, c0, spec: LoopSpec, t0=0.0,
             sensor=None, sparams=None, s0=None, rparams=None):
    """Run ``spec`` from ``(t0, x0)``; returns the final carry and the records.

    ``controller`` (static) with its ``cparams`` and initial state ``c0``; an optional
    ``sensor`` (static) with ``sparams`` and initial state ``s0`` sits between the
    plant and the controller; ``rparams`` (a ``ReferenceProfile``, optional) is the
    reference, evaluated at every sample and handed to the controller. Records are stacked along a leading axis of
    ``spec.n_blocks + 1``: the sample at the start of each block and the final instant.
    """
    carry = Carry(x=x0, c=c0, i=jnp.asarray(0), status=jnp.asarray(0), t_fail=jnp.asarray(jnp.inf),
                  u=plant_input(), s=s0)
    ground = ground_altitude(p, x0, t0)

    def block(carry, _):
        carry, rec = _sample(controller, cparams, sensor, sparams, p, spec, t0, carry, True, ground, rparams)

        def inner(c, _):
            c, _ = _sample(controller, cparams, sensor, sparams, p, spec, t0, c, False, ground, rparams)
            return c, None

        carry, _ = jax.lax.scan(inner, carry, None, length=spec.save_every - 1)
        return carry, rec

    carry, recs = jax.lax.scan(block, carry, None, length=spec.n_blocks)
    t_end = t0 + carry.i * spec.dt_sample
    meas, _, u, info, _ = _measure_and_command(controller, cparams, sensor, sparams, p, carry, t_end, rparams)
    code = state_is_valid(carry.x, meas, ground)
    newly = (carry.status == 0) & (code != 0)
    status = jnp.where(newly, code, carry.status)
    t_fail = jnp.where(newly, t_end, carry.t_fail)
    carry = carry._replace(status=status, t_fail=t_fail)
    last = (t_end, meas, u, info, status == 0)
    recs = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, jnp.asarray(b)[None]], axis=0), recs, last)
    return carry, recs

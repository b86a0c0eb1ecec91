"""The one closed loop: prepare a flight, run it, record it, for every driver.

``prepare(scenario, controller, parameters)`` does the host-side work once (validate the
controller's parameters, build it against a ``DesignContext``, trim where the controller
asks, size the run) and returns a ``ClosedLoop``: a PyTree of numbers (the plant, the
initial state, the controller's, the components' and the reference's parameters) plus
static structure (the controller and the non-ideal components, ``rlvsim.realism``, the
``LoopSpec``). ``run(loop)``
flies it and returns ``Records``, a named PyTree; ``result_of(loop, records)`` turns them
into the xarray ``SimulationResult``. ``rlvsim.simulate``, campaigns (``vmap`` over
loops whose numbers differ), the NESC runner, ``compare`` and gradient work (``jax.grad``
through ``run``) all go through these three functions.

A run is a sequence of controller samples of period ``spec.dt_sample``. At each sample
the plant's outputs are evaluated (``FlightOutputs`` at that instant); the environment's
non-ideal components (gusts, density) give the air mass's inputs for the sample; the
measurement components (gyros, navigation, deflection sensors, ``[measurement]``) give
what the controller reads; the controller updates its own state and issues a command;
the command components (a computation delay) pass it on; it is held over the sample
(zero-order hold) while the plant integrates ``spec.substeps`` RK4 steps. Every
``spec.save_every`` samples the true outputs, the command, the controller's diagnostics
and the components' records (the measured values among them) are recorded, and once
more at the end time. Without components (``realism`` None) none of this is traced.

The same pieces serve a step-at-a-time driver: ``reset(loop)`` gives the loop's carry at
the first sample, ``step(loop, carry)`` advances it by one controller sample and returns
that sample's record, ``observe(loop, carry)`` records the instant the carry is at
without advancing it. All three are pure and traceable.

A run that becomes invalid (``state_is_valid``) is frozen from that sample on: its status
and failure time are kept in the carry, later records are flagged invalid. Nothing raises
inside the loop, so one bad member does not stop a batch.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple, TypeVar

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from rlvsim._pytree import is_traced, pytree_dataclass, replace, static_field, tree_where
from rlvsim.control.reference import sample as reference_sample
from rlvsim.dynamics.rigid_body import (
    FlightOutputs,
    PlantInput,
    PlantParams,
    PlantState,
    evaluate,
    plant_input,
    state_is_valid,
    with_actuator_state,
)
from rlvsim.sim import executables, integrators
from rlvsim.sim.integrators import evaluate_remat, rk4_step

_T = TypeVar("_T")


class LoopSpec(NamedTuple):
    """Static layout of a run (hashable): ``dt_sample`` the controller's sample period (s),
    ``substeps`` RK4 steps per sample, ``n_blocks`` output intervals of ``save_every``
    samples each; ``t_final`` the run's length (s); ``precision`` the arithmetic
    (``rlvsim.sim.precision``)."""

    dt_sample: float
    substeps: int
    n_blocks: int
    save_every: int
    precision: str = "float64"

    @property
    def t_final(self) -> float:
        return self.n_blocks * self.save_every * self.dt_sample


@dataclasses.dataclass(frozen=True)
class RunMeta:
    """What a result needs to describe the run, kept outside the compiled program
    (hashable; ``run`` strips it before compiling, so runs that differ only here share
    one compiled function)."""

    scenario: str
    vehicle: str
    controller: str
    earth_model: str
    step_s: float
    #: the controller's sample rate (Hz); None for an open-loop run
    sample_rate_hz: float | None
    tracks_reference: bool = True
    #: the controller's DIAGNOSTICS as ``(key, dims, unit, long name)`` rows
    diagnostics: tuple[tuple[str, tuple[str, ...], str, str], ...] = ()
    has_throttle: bool = False
    #: further dataset attributes as ``(name, value)`` pairs (a trim's results)
    attrs: tuple[tuple[str, Any], ...] = ()
    #: the planned length of the run (s)
    duration_s: float | None = None


@pytree_dataclass
class ClosedLoop:
    """A prepared flight: numbers (PyTree children) and structure (static). SI units and
    radians throughout: ``plant`` the true plant (``PlantParams``: Earth, atmosphere, wind,
    vehicle, with the scenario's mismatch), ``x0`` the initial ``PlantState`` (position and
    velocity in the inertial frame I, the attitude quaternion ``q_BI`` of the body axes B
    relative to I, body rates ``omega_BI_B`` in B, surface deflections; docs/frames.md),
    ``cparams`` the controller's numbers, ``rparams`` the reference's (``ReferenceProfile``),
    ``t0`` the start time (s)."""

    plant: PlantParams
    x0: PlantState
    cparams: Any
    rparams: Any = None
    #: the non-ideal components' numbers (``rlvsim.realism.ChainParams``), or None
    realism_params: Any = None
    controller: Any = static_field(default=None)
    #: the non-ideal components (``rlvsim.realism.Chain``), or None: an ideal flight
    realism: Any = static_field(default=None)
    spec: LoopSpec = static_field(default=None)
    #: run in host-side chunks of this many output intervals (0: one compiled loop)
    chunk_blocks: int = static_field(default=0)
    #: for reverse mode: keep the carry only at checkpoints and recompute the samples
    #: between them (``advance``); the forward run computes the same history
    checkpoint: bool = static_field(default=False)
    meta: RunMeta | None = static_field(default=None)
    #: the start time (s; static: the times are ``t0 + i dt`` folded at compile time)
    t0: float = static_field(default=0.0)


@pytree_dataclass
class LoopCarry:
    """The state of a run between two controller samples: the plant's ``x`` (SI, frames as
    in ``ClosedLoop.x0``), the controller's ``c``, the samples taken ``i``, the ``status``
    (0 while valid, then the ``Status`` code) and ``t_fail`` (s; inf while valid), the
    command ``u`` held over the last sample (``PlantInput``: deflections in rad, throttle
    0-1), the components' states ``s`` and ``ground`` (m of altitude)."""

    x: PlantState
    c: Any  # controller state
    i: jnp.ndarray  # samples taken
    status: jnp.ndarray  # 0 while valid, then the Status code
    t_fail: jnp.ndarray  # when it became invalid (inf while valid)
    u: PlantInput  # the command held over the last sample
    s: Any  # the non-ideal components' states (a tuple, or None)
    ground: jnp.ndarray  # altitude (m) below which the run has hit the ground


@pytree_dataclass
class Sample:
    """One recorded instant: ``time`` (s), what the plant put out (``outputs``: the true
    ``FlightOutputs``, SI and rad: attitude relative to local NED as 3-2-1 Euler angles,
    body rates in body axes, velocity in NED), what the controller commanded
    (``plant_input``, rad), its diagnostics (``info``: ``command`` and ``error`` in rad where
    a reference is flown), the non-ideal components' records (``realism``: the measured
    values among them, SI) and ``valid``."""

    time: jnp.ndarray
    outputs: FlightOutputs
    plant_input: PlantInput
    info: dict[str, Any]
    valid: jnp.ndarray
    realism: dict[str, Any] = dataclasses.field(default_factory=dict)


@pytree_dataclass
class Records:
    """A run's history (``Sample`` fields stacked along time, ``spec.n_blocks + 1``
    samples; SI units and radians, frames as in ``Sample``) and how it ended (``status``,
    ``t_fail`` in s). ``rlvsim.sim.result.result_of`` turns it into the degree-valued
    xarray dataset."""

    time: jnp.ndarray
    outputs: FlightOutputs
    plant_input: PlantInput
    info: dict[str, jax.Array]
    valid: jnp.ndarray
    status: jnp.ndarray
    t_fail: jnp.ndarray
    #: the controller's state at the end (its counters: ``n_regularised``)
    controller_state: Any
    final: LoopCarry
    #: the non-ideal components' records, stacked (empty without components)
    realism: dict[str, jax.Array] = dataclasses.field(default_factory=dict)


def ground_altitude(p: PlantParams, x0: PlantState, t0: ArrayLike) -> jax.Array:
    """The altitude (m) below which a run has hit the ground: 0 m for a run that starts at
    or above sea level (to within 1 m), else none (-inf; it may fly down to the
    atmosphere model's floor). See sim.status."""
    _, out0 = evaluate(t0, x0, plant_input(), p)
    return jnp.where(out0.altitude >= -1.0, 0.0, -jnp.inf)


def initial_measurement(loop: ClosedLoop) -> FlightOutputs:
    """The plant's outputs at the loop's start (no command yet)."""
    out: FlightOutputs = evaluate(loop.t0, loop.x0, plant_input(), loop.plant)[1]
    return out


def reset(loop: ClosedLoop) -> LoopCarry:
    """The carry at the first sample: the controller's and the components' initial states
    from the first measurement, the plant's state with the actuator states its model has
    (``with_actuator_state``)."""
    from rlvsim.sim.controller_errors import guarded

    x0 = with_actuator_state(loop.x0, loop.plant)
    meas0 = initial_measurement(loop)
    with guarded(loop.controller, "init"):
        c0 = loop.controller.init(loop.cparams, meas0)
    s0 = None if loop.realism is None else loop.realism.init(loop.realism_params, meas0)
    u0 = (
        plant_input()
        if loop.realism is None
        else loop.realism.neutral_input(loop.realism_params, s0, loop.t0, meas0, plant_input())
    )
    return LoopCarry(
        x=x0,
        c=c0,
        s=s0,
        u=u0,
        i=jnp.asarray(0),
        status=jnp.asarray(0),
        t_fail=jnp.asarray(jnp.inf),
        ground=ground_altitude(loop.plant, loop.x0, loop.t0),
    )


def _measure_and_command(
    loop: ClosedLoop, carry: LoopCarry, t: ArrayLike
) -> tuple[FlightOutputs, Any, PlantInput, dict[str, Any], Any, dict[str, Any]]:
    """The environment's inputs, the measurement, the reference, the controller, the
    command as the plant gets it. With a reference, ``info`` also holds the ``command``
    (``ref.y``) and the ``error`` (``ref.y`` minus the true attitude: the tracking error
    as flown, whatever the instruments read), recorded by the simulation for every
    controller. Returns the true outputs, the controller's new state, the plant's input,
    ``info``, the components' new states and their records."""
    from rlvsim.sim.controller_errors import check_step_output, check_step_state, guarded

    meas: FlightOutputs
    _, meas = evaluate_remat(t, carry.x, carry.u, loop.plant)
    chain, cp = loop.realism, loop.realism_params
    air: dict[str, Any] = {}
    records: dict[str, Any] = {}
    s_new, seen = carry.s, meas
    if chain is not None:
        s_new, air, rec_env = chain.environment(cp, s_new, t, meas)
        s_new, seen, rec_meas = chain.measure(cp, s_new, t, meas)
        records = {**rec_env, **rec_meas}
    ref = None if loop.rparams is None else reference_sample(loop.rparams, t)

    def command(cparams: Any, c: Any, t: ArrayLike, seen: FlightOutputs, ref: Any) -> tuple[Any, PlantInput, Any]:
        with guarded(loop.controller, "step"):
            out = loop.controller.step(cparams, c, t, seen, ref)
        c_new, u, info = check_step_output(out, loop.controller)
        return check_step_state(c_new, c, loop.controller), u, info

    c_new, u, info = jax.checkpoint(command, prevent_cse=False)(loop.cparams, carry.c, t, seen, ref)
    if chain is not None:
        s_new, u, rec_cmd = chain.command(cp, s_new, u)
        records = {**records, **rec_cmd}
        if air:
            u = replace(u, **air)
    if ref is not None:
        info = {**info, "command": ref.y, "error": ref.y - jnp.stack([meas.roll, meas.pitch, meas.yaw])}
    return meas, c_new, u, info, s_new, records


def first_command(loop: ClosedLoop) -> tuple[FlightOutputs, PlantInput]:
    """What the plant puts out at the start and the controller's first command (the trim
    with the controller in the loop zeroes the accelerations under it)."""
    carry = reset(loop)
    meas, _, u, _, _, _ = _measure_and_command(loop, carry, loop.t0)
    return meas, u


def _substeps(p: PlantParams, spec: LoopSpec, t: ArrayLike, x: PlantState, u: PlantInput) -> PlantState:
    """``spec.substeps`` RK4 steps from ``(t, x)`` under the held input ``u``: one step
    inline, more in a compiled loop (``fori_loop``: the program's size does not grow with
    the number of substeps)."""
    dt = spec.dt_sample / spec.substeps
    if spec.substeps == 1:
        return rk4_step(t, x, u, p, dt)[0]
    x_end: PlantState = jax.lax.fori_loop(0, spec.substeps, lambda k, xk: rk4_step(t + k * dt, xk, u, p, dt)[0], x)
    return x_end


def step(loop: ClosedLoop, carry: LoopCarry) -> tuple[LoopCarry, Sample]:
    """One controller sample: measure, command, integrate to the next sample. Returns the
    new carry and the record of the sample's start (its ``valid``: after this sample's
    check)."""
    t = loop.t0 + carry.i * loop.spec.dt_sample
    meas, c_new, u, info, s_new, records = _measure_and_command(loop, carry, t)
    x_new = _substeps(loop.plant, loop.spec, t, carry.x, u)
    code = state_is_valid(carry.x, meas, carry.ground, loop.plant.vehicle.envelope)
    newly = (carry.status == 0) & (code != 0)
    status = jnp.where(newly, code, carry.status)
    t_fail = jnp.where(newly, t, carry.t_fail)
    ok = status == 0
    new = LoopCarry(
        x=tree_where(ok, x_new, carry.x),
        c=tree_where(ok, c_new, carry.c),
        s=tree_where(ok, s_new, carry.s),
        u=tree_where(ok, u, carry.u),
        i=carry.i + 1,
        status=status,
        t_fail=t_fail,
        ground=carry.ground,
    )
    return new, Sample(time=t, outputs=meas, plant_input=u, info=info, valid=ok, realism=records)


def observe(loop: ClosedLoop, carry: LoopCarry) -> tuple[LoopCarry, Sample]:
    """The record of the instant the carry is at (the end of a run), with its validity
    check, without integrating."""
    t = loop.t0 + carry.i * loop.spec.dt_sample
    meas, _, u, info, _, records = _measure_and_command(loop, carry, t)
    code = state_is_valid(carry.x, meas, carry.ground, loop.plant.vehicle.envelope)
    newly = (carry.status == 0) & (code != 0)
    carry = replace(carry, status=jnp.where(newly, code, carry.status), t_fail=jnp.where(newly, t, carry.t_fail))
    return carry, Sample(time=t, outputs=meas, plant_input=u, info=info, valid=carry.status == 0, realism=records)


def advance(loop: ClosedLoop, carry: LoopCarry, n_blocks: int) -> tuple[LoopCarry, Sample]:
    """``n_blocks`` output intervals of ``spec.save_every`` samples; the record of each
    interval's first sample, stacked. The sample is traced once: an interval is a loop of
    ``save_every`` samples that records every sample (a few dozen scalars each) and keeps
    the first record. Taking the first sample out of the loop, to record it alone, would
    trace (and compile) the sample twice. With ``loop.checkpoint`` the intervals are
    nested in segments under ``jax.checkpoint`` (``_checkpointed``), for reverse mode."""
    every = loop.spec.save_every

    def block(carry: LoopCarry, _: None) -> tuple[LoopCarry, Sample]:
        if every == 1:
            return step(loop, carry)

        def sample(c: LoopCarry, _: None) -> tuple[LoopCarry, Sample]:
            return step(loop, c)

        carry, recs = jax.lax.scan(sample, carry, None, length=every)
        first: Sample = jax.tree_util.tree_map(lambda a: a[0], recs)
        return carry, first

    if not loop.checkpoint:
        done: tuple[LoopCarry, Sample] = jax.lax.scan(block, carry, None, length=n_blocks)
        return done
    return _checkpointed(block, carry, n_blocks)


def checkpoint_layout(n_blocks: int) -> tuple[int, int]:
    """``(segments, blocks per segment)`` of a checkpointed run of ``n_blocks`` output
    intervals: about ``sqrt(n_blocks)`` of each, at least ``n_blocks`` in all; exactly
    ``n_blocks`` where it has a divisor between half its square root and its square root."""
    if n_blocks <= 1:
        return max(n_blocks, 1), 1
    root = math.isqrt(n_blocks - 1) + 1  # ceil(sqrt(n_blocks))
    for m in range(root, (root + 1) // 2 - 1, -1):
        if n_blocks % m == 0:
            return n_blocks // m, m
    return -(-n_blocks // root), root


def _checkpointed(block: Any, carry: LoopCarry, n_blocks: int) -> tuple[LoopCarry, Sample]:
    """``n_blocks`` intervals as two nested loops, each body under ``jax.checkpoint``: the
    reverse pass stores the carry at the start of each segment and of each interval of
    the segment being differentiated, and recomputes one interval's samples at a time.
    With ``q`` segments of ``m`` intervals (both about ``sqrt(n_blocks)``) it holds
    ``q + m`` carries and one interval's residuals instead of every sample's: memory grows
    as the square root of the horizon, for about one more forward pass of compute. When
    ``q m`` exceeds ``n_blocks``, the last segment's surplus intervals are flown frozen
    (their carry is not taken) and their records dropped."""
    q, m = checkpoint_layout(n_blocks)
    interval = jax.checkpoint(block, prevent_cse=False)

    def segment(c: LoopCarry, k: jax.Array) -> tuple[LoopCarry, Sample]:
        def one(ci: LoopCarry, j: jax.Array) -> tuple[LoopCarry, Sample]:
            new, rec = interval(ci, None)
            if q * m == n_blocks:
                return new, rec
            return tree_where(k * m + j < n_blocks, new, ci), rec

        done: tuple[LoopCarry, Sample] = jax.lax.scan(one, c, jnp.arange(m))
        return done

    carry, recs = jax.lax.scan(jax.checkpoint(segment, prevent_cse=False), carry, jnp.arange(q))
    flat: Sample = jax.tree_util.tree_map(lambda a: a.reshape((q * m, *a.shape[2:]))[:n_blocks], recs)
    return carry, flat


def _records(samples: Sample, last: Sample, carry: LoopCarry) -> Records:
    stacked: Sample = jax.tree_util.tree_map(
        lambda a, b: jnp.concatenate([a, jnp.asarray(b)[None]], axis=0), samples, last
    )
    return Records(
        time=stacked.time,
        outputs=stacked.outputs,
        plant_input=stacked.plant_input,
        info=stacked.info,
        valid=stacked.valid,
        status=carry.status,
        t_fail=carry.t_fail,
        controller_state=carry.c,
        final=carry,
        realism=stacked.realism,
    )


def _run_whole(loop: ClosedLoop) -> Records:
    carry = reset(loop)
    carry, samples = advance(loop, carry, loop.spec.n_blocks)
    carry, last = observe(loop, carry)
    return _records(samples, last, carry)


_run_compiled = jax.jit(_run_whole)
_reset_compiled = jax.jit(reset)
_advance_compiled = jax.jit(advance, static_argnums=2)
_observe_compiled = jax.jit(observe)


def run(loop: ClosedLoop) -> Records:
    """Fly ``loop`` from ``t0`` for ``spec.t_final`` s; its ``Records`` (SI, rad). Traceable
    (``jit``, ``vmap``, ``grad``) unless the loop runs in host-side chunks
    (``chunk_blocks``). Never raises on a diverging run: its ``status`` and ``t_fail`` say
    what happened and when.

    From the host, where the persistent compilation cache is on, the compiled run comes
    from the run cache (``rlvsim.sim.executables``): a new process that has flown the
    same run before neither traces nor compiles it.

    A ``float32`` loop (``spec.precision``) called from the host is flown under
    ``rlvsim.sim.precision.arithmetic`` with its inputs cast to 32 bits, and its records
    come back widened to float64 NumPy arrays; traced, it is flown in the caller's
    arithmetic (the campaign kernel sets it)."""
    loop = replace(loop, meta=None)  # not part of the compiled program
    precision = loop.spec.precision
    if precision != "float64" and not is_traced(loop):
        from rlvsim.sim.precision import arithmetic, to_host, to_run

        with arithmetic(precision):
            flown = _run(to_run(loop, precision))
        host: Records = to_host(flown)
        return host
    return _run(loop)


def _run(loop: ClosedLoop) -> Records:
    if not loop.chunk_blocks or loop.chunk_blocks >= loop.spec.n_blocks:
        whole = replace(loop, chunk_blocks=0)
        # from the host, the compiled run comes from the run cache where it is on (a new
        # process then neither traces nor compiles it: sim.executables)
        cached = None if is_traced(whole) else executables.compiled(_run_whole, whole)
        records: Records = (cached or _run_compiled)(whole)
        return records
    if is_traced(loop):
        raise ValueError(
            "run: a loop with chunk_blocks runs on the host; prepare it with chunk_blocks=0 "
            "to trace it (jit, vmap, grad)"
        )
    return _run_chunked(loop)


def _run_chunked(loop: ClosedLoop) -> Records:
    """The run in chunks of ``loop.chunk_blocks`` output intervals: one compiled chunk
    serves every duration; the sample counter runs on across chunks, so the times (and
    the history) are those of the whole run."""
    n, k = loop.spec.n_blocks, loop.chunk_blocks
    carry: LoopCarry = _reset_compiled(loop)
    parts: list[Sample] = []
    done = 0
    while done < n:  # a failed run goes on frozen, as in one loop: its later records are flagged invalid
        m = min(k, n - done)
        carry, chunk = _advance_compiled(loop, carry, m)
        parts.append(chunk)
        done += m
    last: Sample
    carry, last = _observe_compiled(loop, carry)
    samples: Sample = jax.tree_util.tree_map(lambda *a: jnp.concatenate(a, axis=0), *parts)
    return _records(samples, last, carry)


def integrator_name() -> str:
    """The name of the plant integrator the loop uses (``sim.integrators``)."""
    return integrators.NAME

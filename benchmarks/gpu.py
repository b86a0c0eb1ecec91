"""Batched throughput on one accelerator: ``python -m benchmarks.gpu [--dry-run] [--json FILE]``.

Three programs, each in float64 and float32 (``rlvsim.sim.precision``: the same program
traced with 32-bit types), each ``jax.jit(jax.vmap(...))`` over a batch of runs:

* ``plant``: case 2's plant as the campaigns fly it (the prepared loop's ``PlantParams``,
  with the scenario's mismatch), RK4 at the scenario's 1-ms step in a ``lax.scan``,
  deflections held, no controller; the batch differs in its initial body rates
  (``benchmarks.workloads._plant_integrator``, ``_batched_states``);
* ``cafhc`` and ``pid``: case 2's closed loop (``rlvsim.sim.closed_loop.run``) with that
  controller, the batch differing in ``density_scale`` (uniform 0.9-1.1) and in its initial
  body rates: the program of ``benchmarks.workloads.campaign_throughput``.

For each program, precision and batch: the compile time (trace, lower, XLA compile), the
best wall time of the compiled call, the runs that completed, runs per second scaled to
the paper's 25-s runs (the loop costs the same per sample throughout), run-samples per
second (plant steps or controller samples), the memory XLA assigns to the program
(``memory_analysis``: temporaries, arguments, outputs) and the device's peak memory in use
(``memory_stats``, where the device reports it), and, beside the measured rate, the bound
that the device's peak bandwidth and arithmetic put on it (``expected_bound``).

**Batch sizes from the device's memory** (``choose_batches``): each program is compiled at
the two smallest candidate batches first (the probes, which are also measured); the slope
of XLA's memory between them is the memory per run, its intercept the fixed part. A batch
fits if ``fixed + per_run x batch`` is at most half the memory the device offers
(``MEMORY_FRACTION`` of ``bytes_limit``, or of the host's memory on a CPU). The candidates
1e3, 1e4 and 1e5 that fit are run; if the largest does not fit, the largest batch that
does (rounded down to one significant digit) is run instead.

**Expected figures.** XLA's ``cost_analysis`` of a compiled program counts each loop body
once, whatever its trip count. For the run programs that is one sample (measurement,
controller, one RK4 stage) plus the run's set-up and its last observation (about 1 %
here); the other stages' evaluations of the equations of motion (``4 x substeps - 1`` per
sample) are added from a program of the plant's ``evaluate`` alone (compiled, not run, at
``EVALUATE_BATCH`` states or the larger probe). Per run and sample (the slope between the
probes, so that what is not batched, the tables and the controller's constants, drops out),
the flops over the device's peak flops and the bytes accessed over its peak bandwidth
bound the rate; the smaller bound is the expected ceiling (vendor data-sheet peaks,
``DEVICE_PEAKS``; no figure on a device without an entry, unless ``--expected NAME``).
The counts are those of the backend that compiled the program: XLA:CPU's fusion on a CPU,
XLA:GPU's on a GPU, so the bytes differ between them.

**Time budget** (``--budget-s``, default 300 s): the probes of every program run first
(cafhc, pid, plant in float64, then the same in float32), then the larger batches in the
same order. Before each row its time is estimated (the program's last compile time, or
the longest compile so far for a new program, plus its runs extrapolated linearly from
the probes); a row that would end past the budget is skipped and recorded as skipped with
the reason (a row once started is not cut off; the budget counts from ``main()``'s call,
importing JAX included). A row that fails (out of memory, say) is recorded with its error
and the others go on.

The full run (``FULL``): batches 1e3, 1e4 and 1e5, closed-loop runs of 0.2 s (200 samples),
plant runs of 200 steps, the best of 2 calls after the first.

``--dry-run``: batches of 2 and 8, runs of 10 ms, one repeat, on whatever device there is
(a CPU in CI: tests/test_gpu_script.py), through every path above. ``--json FILE`` writes
the report (schema ``rlvsim-gpu-bench/1``, units in the names); ``--markdown REPORT``
prints a report's tables as Markdown, ``--expected DEVICE`` with it the expected figures
for another device from the report's counts. ``main()`` is what ``rlvsim bench --gpu``
calls. Needs nothing beyond ``pip install -e ".[test]"`` and, on a GPU, a CUDA jaxlib.
docs/benchmarks.md ("GPU") describes the figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import write_report
from benchmarks.workloads import memory_bytes

SCHEMA = "rlvsim-gpu-bench/1"
PAPER_DURATION_S = 25.0  # s, the paper's runs: rates are scaled to runs of this length
SCENARIO = "case2"
#: the batches the issue asks for; ``choose_batches`` keeps those that fit
CANDIDATE_BATCHES = (1_000, 10_000, 100_000)
#: the share of the device's memory a batch may take (the rest: XLA's workspace, fragmentation)
MEMORY_FRACTION = 0.5
DEFAULT_BUDGET_S = 300.0
#: states of the program that counts one evaluation of the equations of motion (compiled, not run)
EVALUATE_BATCH = 1024
#: (workload, precision) in the order they are measured: the float64 figures first
GROUPS = tuple((w, p) for p in ("float64", "float32") for w in ("cafhc", "pid", "plant"))


# ----------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class Settings:
    """What a run of the script measures. ``duration_s``: the closed-loop runs' length (s);
    ``plant_steps``: RK4 steps of a plant run; ``repeats``: timed calls after the first
    (the best is kept); ``batches``: the candidates, the first two the probes."""

    batches: tuple[int, ...]
    duration_s: float
    plant_steps: int
    repeats: int
    memory_fraction: float = MEMORY_FRACTION
    dry_run: bool = False


FULL = Settings(batches=CANDIDATE_BATCHES, duration_s=0.2, plant_steps=200, repeats=2)
DRY_RUN = Settings(batches=(2, 8), duration_s=0.01, plant_steps=10, repeats=1, dry_run=True)


# ----------------------------------------------------------------------------- device peaks
@dataclass(frozen=True)
class DevicePeaks:
    """A device's peak memory bandwidth and vector (non-tensor-core) arithmetic rates, from
    the vendor's data sheet. ``match``: substrings of JAX's ``device_kind`` (case-insensitive)."""

    name: str
    match: tuple[str, ...]
    bandwidth_bytes_per_s: float
    fp64_flops_per_s: float
    fp32_flops_per_s: float
    source: str

    def flops_per_s(self, precision: str) -> float:
        return self.fp64_flops_per_s if precision == "float64" else self.fp32_flops_per_s


_NVIDIA_H100 = "NVIDIA H100 Tensor Core GPU data sheet"
_NVIDIA_A100 = "NVIDIA A100 Tensor Core GPU data sheet"
#: the first entry whose ``match`` is in the device kind applies (the more specific first)
DEVICE_PEAKS: tuple[DevicePeaks, ...] = (
    DevicePeaks("H100 PCIe", ("h100 pcie",), 2.0e12, 26e12, 51e12, _NVIDIA_H100),
    DevicePeaks("H100 SXM", ("h100",), 3.35e12, 34e12, 67e12, _NVIDIA_H100),
    DevicePeaks("H200 SXM", ("h200",), 4.8e12, 34e12, 67e12, "NVIDIA H200 Tensor Core GPU data sheet"),
    DevicePeaks("A100 40GB", ("a100-sxm4-40gb", "a100-pcie-40gb"), 1.555e12, 9.7e12, 19.5e12, _NVIDIA_A100),
    DevicePeaks("A100 80GB", ("a100",), 2.0e12, 9.7e12, 19.5e12, _NVIDIA_A100),
)


def device_peaks(device_kind: str | None) -> DevicePeaks | None:
    """The ``DEVICE_PEAKS`` entry of a device kind or of an entry's name (``--expected``),
    or None."""
    kind = (device_kind or "").lower()
    for peaks in DEVICE_PEAKS:
        if kind == peaks.name.lower() or any(m in kind for m in peaks.match):
            return peaks
    return None


# ----------------------------------------------------------------------------- the batch rule
BATCH_RULE = (
    "a batch fits if XLA's memory for it, fixed + per_run x batch (the line through the two probes), "
    "is at most {fraction:g} of the device's memory; the candidates that fit are run and, if the largest "
    "does not fit, the largest batch that does, rounded down to one significant digit"
)


@dataclass(frozen=True)
class BatchChoice:
    """The batches to run (ascending), the memory they may use (bytes), the largest batch
    that fits, and the rule in words."""

    batches: tuple[int, ...]
    allowed_bytes: float
    largest_fitting: int
    rule: str


def round_down_1sig(n: int) -> int:
    """``n`` rounded down to one significant digit (40,960 -> 40,000); 0 for ``n < 1``."""
    if n < 1:
        return 0
    scale = 10 ** int(math.floor(math.log10(n)))
    return (n // scale) * scale


def largest_fitting_batch(per_run_bytes: float, fixed_bytes: float, allowed_bytes: float) -> int:
    """The largest batch ``b`` with ``fixed + per_run b <= allowed`` (0 if none)."""
    room = allowed_bytes - max(fixed_bytes, 0.0)
    if room <= 0:
        return 0
    if per_run_bytes <= 0 or not math.isfinite(room):
        return sys.maxsize
    return int(room // per_run_bytes)


def choose_batches(
    candidates: Sequence[int],
    per_run_bytes: float,
    fixed_bytes: float,
    memory_limit_bytes: float,
    fraction: float = MEMORY_FRACTION,
) -> BatchChoice:
    """The batches to run, from the memory per run and the device's memory (``BATCH_RULE``):
    the ``candidates`` that fit within ``fraction x memory_limit_bytes``; if the largest
    candidate does not, the largest batch that fits (one significant digit) is added."""
    allowed = fraction * memory_limit_bytes
    largest = largest_fitting_batch(per_run_bytes, fixed_bytes, allowed)
    fitting = sorted(b for b in candidates if b <= largest)
    if max(candidates) > largest:
        top = round_down_1sig(largest)
        if top >= 1 and (not fitting or top > fitting[-1]):
            fitting.append(top)
    return BatchChoice(tuple(fitting), allowed, largest, BATCH_RULE.format(fraction=fraction))


def line_through(b1: float, y1: float, b2: float, y2: float) -> tuple[float, float]:
    """(slope, intercept) of the line through ``(b1, y1)`` and ``(b2, y2)``."""
    slope = (y2 - y1) / (b2 - b1)
    return slope, y1 - slope * b1


# ----------------------------------------------------------------------------- expected figures
def expected_bound(
    flops_per_run_sample: float,
    bytes_per_run_sample: float,
    samples_per_25s_run: float,
    peaks: DevicePeaks | None,
    precision: str,
) -> dict:
    """The ceiling the device's peaks put on a program: run-samples per second from the
    arithmetic (``flops / peak flops``) and from the memory traffic (``bytes / peak
    bandwidth``), the smaller of the two, and that in 25-s runs per second. All None
    without ``peaks``."""
    if peaks is None:
        return {
            "device": None,
            "flops_bound_run_samples_per_s": None,
            "memory_bound_run_samples_per_s": None,
            "bound_by": None,
            "bound_run_samples_per_s": None,
            "bound_runs_per_s_25s": None,
        }
    by_flops = peaks.flops_per_s(precision) / flops_per_run_sample if flops_per_run_sample > 0 else math.inf
    by_memory = peaks.bandwidth_bytes_per_s / bytes_per_run_sample if bytes_per_run_sample > 0 else math.inf
    bound = min(by_flops, by_memory)
    return {
        "device": peaks.name,
        "flops_bound_run_samples_per_s": _finite(by_flops),
        "memory_bound_run_samples_per_s": _finite(by_memory),
        "bound_by": "memory bandwidth" if by_memory <= by_flops else "arithmetic",
        "bound_run_samples_per_s": _finite(bound),
        "bound_runs_per_s_25s": _finite(bound / samples_per_25s_run),
    }


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# ----------------------------------------------------------------------------- the budget
def estimate_row_s(compile_s: float, probe_walls: Sequence[tuple[int, float]], batch: int, repeats: int) -> float:
    """A row's expected time: ``compile_s`` plus ``1 + repeats`` calls, each extrapolated
    linearly in the batch from the probes' ``(batch, wall s)`` (at least the largest
    probe's wall time; none known: the compile alone)."""
    if not probe_walls:
        return compile_s
    pts = sorted(probe_walls)
    wall = pts[-1][1]
    if len(pts) >= 2 and pts[-1][0] != pts[-2][0]:
        slope, intercept = line_through(pts[-2][0], pts[-2][1], pts[-1][0], pts[-1][1])
        wall = max(wall, intercept + slope * batch)
    return compile_s + (1 + repeats) * wall


# ----------------------------------------------------------------------------- the device
def _host_memory_bytes() -> int | None:
    """Physical memory of this machine (``/proc/meminfo``'s MemTotal, else ``sysconf``)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _memory_stats(device) -> dict | None:
    try:
        return device.memory_stats()
    except Exception:  # some backends raise instead of returning None
        return None


def describe_device() -> dict:
    """JAX's first device: platform, kind, how many, the memory it offers and where that
    figure comes from (``memory_stats()['bytes_limit']``, or the host's memory)."""
    import jax

    dev = jax.devices()[0]
    stats = _memory_stats(dev)
    if stats and stats.get("bytes_limit"):
        limit, source = int(stats["bytes_limit"]), "device memory_stats()['bytes_limit']"
    else:
        limit, source = _host_memory_bytes(), "host physical memory (MemTotal): the device reports none"
    try:
        version = dev.client.platform_version
    except Exception:
        version = None
    return {
        "platform": dev.platform,
        "device_kind": dev.device_kind,
        "device_count": jax.device_count(),
        "platform_version": version,
        "memory_limit_bytes": limit,
        "memory_limit_gib": None if limit is None else limit / 2**30,
        "memory_source": source,
        "reports_memory_stats": bool(stats),
    }


def device_peak_mib() -> float | None:
    """The device's peak memory in use by this process so far (MiB), where it reports it."""
    import jax

    stats = _memory_stats(jax.devices()[0])
    if not stats or "peak_bytes_in_use" not in stats:
        return None
    return stats["peak_bytes_in_use"] / 2**20


# ----------------------------------------------------------------------------- the programs
@dataclass
class Program:
    """A batched program: ``fn(*inputs(batch))``, jitted and compiled per batch;
    ``samples_per_run`` controller samples (plant: RK4 steps) of ``sample_s`` s each;
    ``completed(outputs)`` counts the runs that completed; ``stage_evaluations``: the
    evaluations of the equations of motion per sample (4 per RK4 step)."""

    workload: str
    precision: str
    description: str
    fn: Callable
    inputs: Callable[[int], tuple]
    samples_per_run: int
    sample_s: float
    completed: Callable[[Any], int]
    stage_evaluations: int


def _prepared_loop(controller: str, duration_s: float):
    """Case 2's ``ClosedLoop`` with ``controller`` for runs of ``duration_s`` (float64)."""
    from benchmarks.common import scenario_with
    from benchmarks.workloads import closed_loop_inputs
    from rlvsim._pytree import replace

    loop = replace(closed_loop_inputs(scenario_with(SCENARIO, duration_s), controller), meta=None)
    if loop.realism is not None:
        raise ValueError(f"{SCENARIO} has non-ideal components: not batched here")
    return loop


def campaign_program(loop, controller: str, precision: str, duration_s: float, seed: int = 0) -> Program:
    """The batched closed loop of ``campaign_throughput``; call under ``arithmetic(precision)``."""
    import jax

    from benchmarks.workloads import campaign_inputs, campaign_run
    from rlvsim.sim.precision import to_run

    loop = to_run(loop, precision)
    spec = loop.spec
    one = campaign_run(loop)

    def inputs(batch: int) -> tuple:
        return campaign_inputs(loop.x0, batch, precision, seed)

    return Program(
        workload=controller,
        precision=precision,
        description=f"{SCENARIO}, {controller.upper()}, {duration_s:g}-s runs",
        fn=jax.vmap(one),
        inputs=inputs,
        samples_per_run=spec.n_blocks * spec.save_every,
        sample_s=spec.dt_sample,
        completed=lambda out: int(np.sum(np.asarray(out[0]) == 0)),
        stage_evaluations=4 * spec.substeps,
    )


def plant_program(loop, precision: str, n_steps: int, step_s: float) -> Program:
    """The batched plant of ``plant_steps`` on ``loop``'s plant and initial state; call
    under ``arithmetic(precision)``."""
    import jax

    from benchmarks.workloads import _batched_states, _plant_integrator
    from rlvsim.dynamics.rigid_body import plant_input
    from rlvsim.sim.precision import to_run

    p, x0 = to_run((loop.plant, loop.x0), precision)
    u = to_run(plant_input(deflection_command=x0.deflection), precision)
    integrate = _plant_integrator(n_steps, step_s)

    def inputs(batch: int) -> tuple:
        return p, to_run(_batched_states(x0, batch), precision), u

    def completed(x) -> int:
        return int(np.sum(np.all(np.isfinite(np.asarray(x.q_BI)), axis=-1)))

    return Program(
        workload="plant",
        precision=precision,
        description=f"{SCENARIO} plant, RK4 at {step_s * 1e3:g} ms, {n_steps} steps",
        fn=jax.vmap(integrate, in_axes=(None, 0, None)),
        inputs=inputs,
        samples_per_run=n_steps,
        sample_s=step_s,
        completed=completed,
        stage_evaluations=4,
    )


def evaluate_program(loop, precision: str) -> Program:
    """The plant's equations of motion alone (``rigid_body.evaluate``), batched over the
    time, the state and the input (traced, as in the loop; the plant's numbers constant, as
    in the campaign's program): the cost of one RK4 stage, which XLA's loop counts leave out
    of the other stages."""
    import jax
    import jax.numpy as jnp

    from benchmarks.workloads import _batched_states
    from rlvsim.dynamics.rigid_body import evaluate, plant_input
    from rlvsim.sim.precision import to_run

    p, x0 = to_run((loop.plant, loop.x0), precision)
    u = to_run(plant_input(deflection_command=x0.deflection), precision)

    def derivative(t, x, u_k):
        return evaluate(t, x, u_k, p)[0]

    def inputs(batch: int) -> tuple:
        tile = lambda a: jnp.broadcast_to(a, (batch, *jnp.shape(a)))  # noqa: E731
        t = jnp.asarray(to_run(np.linspace(0.0, loop.spec.dt_sample, batch), precision))
        return t, to_run(_batched_states(x0, batch), precision), jax.tree_util.tree_map(tile, u)

    return Program(
        workload="evaluate",
        precision=precision,
        description="the equations of motion, one evaluation",
        fn=jax.vmap(derivative),
        inputs=inputs,
        samples_per_run=1,
        sample_s=loop.spec.dt_sample,
        completed=lambda out: 0,
        stage_evaluations=1,
    )


# ----------------------------------------------------------------------------- measuring
def compile_program(fn: Callable, inputs: tuple):
    """``jax.jit(fn)`` traced, lowered and compiled for ``inputs``: (compiled, seconds)."""
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*inputs).compile()
    return compiled, time.perf_counter() - t0


def cost_counts(compiled) -> dict:
    """XLA's ``cost_analysis`` of a compiled program: flops, transcendentals, bytes accessed
    (each loop body counted once)."""
    cost = compiled.cost_analysis()
    if isinstance(cost, (list, tuple)):  # older JAX: one dict per computation
        cost = cost[0] if cost else {}
    cost = cost or {}
    return {
        "flops": float(cost.get("flops", 0.0)),
        "transcendentals": float(cost.get("transcendentals", 0.0)),
        "bytes_accessed": float(cost.get("bytes accessed", 0.0)),
    }


def time_compiled(compiled, inputs: tuple, repeats: int):
    """(first call s, best of ``repeats`` further calls s, last outputs); the inputs are on
    the device before the clock starts."""
    import jax

    inputs = jax.block_until_ready(jax.device_put(inputs))
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled(*inputs))
    first = time.perf_counter() - t0
    best = first
    for _ in range(repeats):
        del out
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(*inputs))
        best = min(best, time.perf_counter() - t0)
    return first, best, out


# ----------------------------------------------------------------------------- the run
class _NotRun(Exception):
    """A row compiled but not run (its batch does not fit): recorded as skipped."""


@dataclass
class _Group:
    """One (workload, precision): its program's probes, memory line, costs and choice."""

    workload: str
    precision: str
    description: str = ""
    samples_per_run: int | None = None
    sample_s: float | None = None
    stage_evaluations: int | None = None
    compile_s: list[float] = field(default_factory=list)
    probes: dict[int, dict] = field(default_factory=dict)  # batch -> memory and cost counts
    probe_walls: list[tuple[int, float]] = field(default_factory=list)
    summary: dict = field(default_factory=dict)

    @property
    def controller(self) -> str:
        """The prepared loop the program flies (the plant: PID's loop's plant and state)."""
        return "pid" if self.workload == "plant" else self.workload


class _Run:
    """The measurement in progress: settings, budget, device, prepared loops, rows."""

    def __init__(
        self,
        settings: Settings,
        budget_s: float,
        expected: str | None,
        progress: Callable[[str], None],
        started: float | None = None,
    ):
        self.settings = settings
        self.budget_s = budget_s
        self.t0 = time.perf_counter() if started is None else started
        self.device = describe_device()
        kind = expected or (self.device["device_kind"] if self.device["platform"] != "cpu" else None)
        self.peaks = device_peaks(kind)
        if expected is not None and self.peaks is None:
            known = ", ".join(p.name for p in DEVICE_PEAKS)
            raise ValueError(f"--expected {expected!r}: no such device; known: {known}")
        self.progress = progress
        self.loops: dict[str, Any] = {}
        self.prepare_s: dict[str, float] = {}
        #: precision -> XLA's counts of one evaluation of the equations of motion, per state
        self.evaluate_cost: dict[str, dict] = {}
        self.groups = {(w, p): _Group(w, p) for w, p in GROUPS}
        self.rows: list[dict] = []

    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t0

    def loop(self, controller: str):
        if controller not in self.loops:
            t0 = time.perf_counter()
            self.loops[controller] = _prepared_loop(controller, self.settings.duration_s)
            self.prepare_s[controller] = time.perf_counter() - t0
        return self.loops[controller]

    def program(self, g: _Group) -> Program:
        loop = self.loop(g.controller)
        if g.workload == "plant":
            return plant_program(loop, g.precision, self.settings.plant_steps, loop.spec.dt_sample)
        return campaign_program(loop, g.workload, g.precision, self.settings.duration_s)

    # -- one row
    def estimate(self, g: _Group, batch: int) -> float:
        compiles = [c for h in self.groups.values() for c in h.compile_s]
        compile_s = g.compile_s[-1] if g.compile_s else max(compiles, default=0.0)
        return estimate_row_s(compile_s, g.probe_walls, batch, self.settings.repeats)

    def row(self, g: _Group, batch: int | None, probe: bool) -> dict:
        """Measure one row, or record why not (budget, memory, error)."""
        base = {"workload": g.workload, "precision": g.precision, "batch": batch, "probe": probe}
        if batch is None:
            reason = g.summary.get("not_chosen", "the probes did not complete: no memory per run")
            return self._record({**base, "status": "skipped", "reason": reason})
        estimate = self.estimate(g, batch)
        left = self.budget_s - self.elapsed_s()
        if estimate > left or left <= 0:
            reason = f"time budget: about {estimate:.0f} s needed, {max(left, 0):.0f} s of {self.budget_s:g} s left"
            return self._record({**base, "status": "skipped", "reason": reason, "estimate_s": estimate})
        self.progress(f"{g.workload} {g.precision} batch {batch:,} ...")
        from rlvsim.sim.precision import arithmetic

        try:
            with arithmetic(g.precision):
                measured = self._measure(g, batch, probe)
        except _NotRun as e:
            return self._record({**base, "status": "skipped", "reason": str(e)})
        except Exception as e:  # recorded, and the other rows go on
            return self._record({**base, "status": "error", "error": f"{type(e).__name__}: {e}"[:2000]})
        return self._record({**base, "status": "ok", "estimate_s": estimate, **measured})

    def _record(self, row: dict) -> dict:
        row["elapsed_s"] = self.elapsed_s()
        self.rows.append(row)
        return row

    def _measure(self, g: _Group, batch: int, probe: bool) -> dict:
        prog = self.program(g)
        g.description, g.samples_per_run, g.sample_s = prog.description, prog.samples_per_run, prog.sample_s
        g.stage_evaluations = prog.stage_evaluations
        inputs = prog.inputs(batch)
        compiled, compile_s = compile_program(prog.fn, inputs)
        g.compile_s.append(compile_s)
        mem = memory_bytes(compiled)
        if probe:
            g.probes[batch] = {"memory_bytes": mem, "compile_s": compile_s, **cost_counts(compiled)}
            if len(g.probes) == len(self.settings.batches[:2]):  # the last probe: the line, the choice
                if g.precision not in self.evaluate_cost:
                    self._evaluate_cost(g, max(batch, EVALUATE_BATCH))
                self.summarise(g)
                chosen = g.summary.get("batches_chosen")
                if chosen is not None and batch not in chosen:
                    raise _NotRun(
                        f"does not fit: {_fmt(mem / 2**20)} MiB, more than "
                        f"{_fmt(g.summary['memory_allowed_mib'])} MiB allowed (compiled only, for the memory line)"
                    )
        first, best, out = time_compiled(compiled, inputs, self.settings.repeats)
        completed = prog.completed(out)
        del out, compiled
        if probe:
            g.probe_walls.append((batch, best))
        run_samples = batch * prog.samples_per_run
        samples_25s = PAPER_DURATION_S / prog.sample_s
        return {
            "compile_s": compile_s,
            "first_run_s": first,
            "wall_s": best,
            "completed": completed,
            "run_samples_per_s": run_samples / best,
            "runs_per_s_25s": run_samples / best / samples_25s,
            "xla_memory_mib": None if mem is None else mem / 2**20,
            "device_peak_mib": device_peak_mib(),
        }

    def _evaluate_cost(self, g: _Group, batch: int) -> None:
        """XLA's counts of one evaluation of the equations of motion, per state: compiled (not
        run) at ``batch`` states, over which its unbatched part (the plant's tables) spreads."""
        try:
            prog = evaluate_program(self.loop(g.controller), g.precision)
            compiled, compile_s = compile_program(prog.fn, prog.inputs(batch))
        except Exception as e:  # the stages are then left out of the counts, and the report says so
            self.evaluate_cost[g.precision] = {"error": f"{type(e).__name__}: {e}"[:500]}
            return
        counts = cost_counts(compiled)
        self.evaluate_cost[g.precision] = {k: v / batch for k, v in counts.items()} | {
            "batch": batch,
            "compile_s": compile_s,
        }

    # -- a program's memory line, costs and choice of batches
    def summarise(self, g: _Group) -> None:
        probes = sorted(g.probes)
        if len(probes) < 2 or any(g.probes[b]["memory_bytes"] is None for b in probes):
            g.summary = {"not_chosen": "the probes did not complete (or XLA reports no memory): no memory per run"}
            return
        (b1, b2) = probes[:2]
        per_run, fixed = line_through(b1, g.probes[b1]["memory_bytes"], b2, g.probes[b2]["memory_bytes"])
        limit = self.device["memory_limit_bytes"] or math.inf  # unknown: every candidate is tried
        choice = choose_batches(self.settings.batches, per_run, fixed, limit, self.settings.memory_fraction)
        body = {}
        for key in ("flops", "transcendentals", "bytes_accessed"):
            body[key] = line_through(b1, g.probes[b1][key], b2, g.probes[b2][key])[0]
        ev = self.evaluate_cost.get(g.precision) or {}
        added = (g.stage_evaluations or 1) - 1 if "flops" in ev else 0
        per_sample = {k: body[k] + added * ev.get(k, 0.0) for k in body}
        samples_25s = PAPER_DURATION_S / g.sample_s
        g.summary = {
            "memory_per_run_mib": per_run / 2**20,
            "memory_fixed_mib": fixed / 2**20,
            "memory_allowed_mib": choice.allowed_bytes / 2**20,
            "largest_fitting_batch": choice.largest_fitting if choice.largest_fitting < sys.maxsize else None,
            "batches_chosen": list(choice.batches),
            "loop_body_per_run": body,
            "evaluate_per_state": ev,
            "stage_evaluations_added": added,
            "flops_per_run_sample": per_sample["flops"],
            "transcendentals_per_run_sample": per_sample["transcendentals"],
            "bytes_per_run_sample": per_sample["bytes_accessed"],
            "samples_per_25s_run": samples_25s,
            "expected": expected_bound(
                per_sample["flops"], per_sample["bytes_accessed"], samples_25s, self.peaks, g.precision
            ),
        }


def measure(
    settings: Settings = FULL,
    budget_s: float = DEFAULT_BUDGET_S,
    expected: str | None = None,
    progress: Callable[[str], None] = lambda msg: None,
    started: float | None = None,
) -> dict:
    """Run the measurement (``GROUPS`` x batches, within ``budget_s`` of ``started``, a
    ``time.perf_counter()``, default now); returns the report."""
    from benchmarks.harness import machine_info

    run = _Run(settings, budget_s, expected, progress, started)
    probes = settings.batches[:2]
    for key in GROUPS:  # the probes of every program first
        g = run.groups[key]
        for batch in probes:
            run.row(g, batch, probe=True)
        if not g.summary:
            run.summarise(g)
    for key in GROUPS:  # then the larger batches that fit
        g = run.groups[key]
        if "batches_chosen" not in g.summary:
            run.row(g, None, probe=False)
            continue
        for batch in g.summary["batches_chosen"]:
            if batch not in probes:
                run.row(g, batch, probe=False)
    _bounds_beside_rows(run.rows, {key: g.summary for key, g in run.groups.items()})
    programs = []
    for (w, p), g in run.groups.items():
        programs.append(
            {
                "workload": w,
                "precision": p,
                "description": g.description,
                "samples_per_run": g.samples_per_run,
                "sample_s": g.sample_s,
                "probe_batches": sorted(g.probes),
                "probes": {str(b): v for b, v in sorted(g.probes.items())},
                "compile_s": g.compile_s,
                **g.summary,
            }
        )
    return {
        "schema": SCHEMA,
        "dry_run": settings.dry_run,
        "budget_s": budget_s,
        "wall_s": run.elapsed_s(),
        "machine": machine_info(),
        "device": run.device,
        "peaks": None if run.peaks is None else asdict(run.peaks),
        "expected_for": None if run.peaks is None else run.peaks.name,
        "settings": asdict(settings),
        "scenario": SCENARIO,
        "scaled_to_s": PAPER_DURATION_S,
        "prepare_s": run.prepare_s,
        "batch_rule": BATCH_RULE.format(fraction=settings.memory_fraction),
        "definitions": DEFINITIONS,
        "programs": programs,
        "rows": run.rows,
    }


def _bounds_beside_rows(rows: list[dict], summaries: dict) -> None:
    """Each row's program's expected bound, and the measured rate's fraction of it."""
    for row in rows:
        summary = summaries.get((row["workload"], row["precision"]), {})
        bound = (summary.get("expected") or {}).get("bound_runs_per_s_25s")
        row["bound_runs_per_s_25s"] = bound
        rate = row.get("runs_per_s_25s")
        row["fraction_of_bound"] = rate / bound if rate is not None and bound else None


def with_expected(report: dict, device: str) -> dict:
    """``report`` with its expected figures for another device of ``DEVICE_PEAKS`` (by name
    or kind), from the XLA counts it holds: ``--markdown REPORT --expected DEVICE``."""
    peaks = device_peaks(device)
    if peaks is None:
        raise ValueError(f"{device!r}: no such device; known: {', '.join(p.name for p in DEVICE_PEAKS)}")
    report = json.loads(json.dumps(report))  # a copy
    for prog in report["programs"]:
        if "flops_per_run_sample" in prog:
            prog["expected"] = expected_bound(
                prog["flops_per_run_sample"],
                prog["bytes_per_run_sample"],
                prog["samples_per_25s_run"],
                peaks,
                prog["precision"],
            )
    _bounds_beside_rows(report["rows"], {(p["workload"], p["precision"]): p for p in report["programs"]})
    report["peaks"], report["expected_for"] = asdict(peaks), peaks.name
    return report


DEFINITIONS = {
    "runs_per_s_25s": "runs per second, scaled to 25-s runs (batch x samples per run / wall s / samples in 25 s)",
    "run_samples_per_s": "controller samples (plant: RK4 steps) of all runs per wall second",
    "compile_s": "trace, lower and XLA-compile the batched program",
    "first_run_s": "the compiled program's first call; wall_s: the best of the later ones",
    "xla_memory_mib": "XLA's memory_analysis of the compiled program: temporaries + arguments + outputs",
    "device_peak_mib": "the device's peak memory in use by this process so far (memory_stats; None on a CPU)",
    "memory_per_run_mib": "slope of xla_memory between the two probe batches; memory_fixed_mib its intercept",
    "flops_per_run_sample": "XLA cost_analysis per run (slope between the probes), loop bodies counted once, "
    "the RK4 stages that counts leaves out added from the plant's evaluate; so transcendentals, bytes",
    "bound_runs_per_s_25s": "min(peak flops / flops, peak bandwidth / bytes) per run-sample, in 25-s runs",
    "fraction_of_bound": "runs_per_s_25s / bound_runs_per_s_25s",
}


# ----------------------------------------------------------------------------- output
def _fmt(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, (int, float)):
        if x != 0 and (abs(x) >= 1e7 or abs(x) < 1e-3):
            return f"{x:.{digits}g}"
        return f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.{digits}g}"
    return str(x)


ROW_COLUMNS = (
    "workload",
    "precision",
    "batch",
    "compile s",
    "run s",
    "completed",
    "runs/s (25-s runs)",
    "run-samples/s",
    "XLA memory MiB",
    "device peak MiB",
    "expected bound runs/s",
    "of bound",
)
PROGRAM_COLUMNS = (
    "workload",
    "precision",
    "flops / run-sample",
    "transcendentals",
    "bytes / run-sample",
    "memory / run MiB",
    "batches chosen",
    "arithmetic bound runs/s",
    "bandwidth bound runs/s",
    "bound by",
)


def row_cells(row: dict) -> list[str]:
    """The cells of a row of the measurements' table."""
    head = [row["workload"], row["precision"], _fmt(row["batch"])]
    if row["status"] != "ok":
        what = row.get("reason") or row.get("error", "")
        return head + [f"{row['status']}: {what}"[:160]] + [""] * (len(ROW_COLUMNS) - 4)
    return head + [
        _fmt(row["compile_s"]),
        _fmt(row["wall_s"]),
        _fmt(row["completed"]),
        _fmt(row["runs_per_s_25s"]),
        _fmt(row["run_samples_per_s"]),
        _fmt(row["xla_memory_mib"]),
        _fmt(row["device_peak_mib"]),
        _fmt(row["bound_runs_per_s_25s"]),
        _fmt(row["fraction_of_bound"], 2),
    ]


def program_cells(prog: dict) -> list[str]:
    """The cells of a row of the programs' table: per-sample counts, memory, the two bounds
    in 25-s runs per second (the smaller is the expected ceiling)."""
    exp = prog.get("expected") or {}
    batches = prog.get("batches_chosen")
    per_run = prog.get("samples_per_25s_run")

    def runs(key: str):
        value = exp.get(key)
        return None if value is None or not per_run else value / per_run

    return [
        prog["workload"],
        prog["precision"],
        _fmt(prog.get("flops_per_run_sample")),
        _fmt(prog.get("transcendentals_per_run_sample")),
        _fmt(prog.get("bytes_per_run_sample")),
        _fmt(prog.get("memory_per_run_mib")),
        ", ".join(f"{b:,}" for b in batches) if batches else "-",
        _fmt(runs("flops_bound_run_samples_per_s")),
        _fmt(runs("memory_bound_run_samples_per_s")),
        exp.get("bound_by") or "-",
    ]


def _title(report: dict) -> str:
    d, m = report["device"], report["machine"]
    mode = " (dry run: not numbers to quote)" if report["dry_run"] else ""
    mem = _fmt(d["memory_limit_gib"])
    return (
        f"rlvsim GPU benchmark{mode}: {d['device_kind']} ({d['platform']}, {mem} GiB), "
        f"jax {m['versions'].get('jax')}, {report['wall_s']:.0f} s of {report['budget_s']:g} s"
    )


def _expected_note(report: dict) -> str:
    p = report.get("peaks")
    if p is None:
        return "expected: n/a (no data-sheet peaks for this device; --expected NAME uses a listed device's)"
    return (
        f"expected: for {p['name']} ({p['source']}: {p['bandwidth_bytes_per_s'] / 1e12:g} TB/s, "
        f"FP64 {p['fp64_flops_per_s'] / 1e12:g} TFLOP/s, FP32 {p['fp32_flops_per_s'] / 1e12:g} TFLOP/s), "
        f"from the XLA counts of this {report['device']['platform']} compilation"
    )


def print_report(report: dict, console=None) -> None:
    """The two tables (measurements, programs) and the notes, with ``rich``."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    table = Table(title=_title(report), title_justify="left")
    for i, col in enumerate(ROW_COLUMNS):
        table.add_column(col, justify="left" if i < 2 else "right")
    for row in report["rows"]:
        table.add_row(*row_cells(row))
    console.print(table)
    programs = Table(title="per program: XLA's counts per run and sample, memory per run, bound", title_justify="left")
    for i, col in enumerate(PROGRAM_COLUMNS):
        programs.add_column(col, justify="left" if i < 2 or col == "bound by" else "right")
    for prog in report["programs"]:
        programs.add_row(*program_cells(prog))
    console.print(programs)
    console.print(f"batches: {report['batch_rule']}.")
    console.print(_expected_note(report))


def markdown(report: dict) -> str:
    """The two tables of ``print_report`` as Markdown (docs/benchmarks.md)."""

    def table(columns, rows) -> list[str]:
        align = ["---" if i < 2 or c in ("batches chosen", "bound by") else "---:" for i, c in enumerate(columns)]
        return [
            "| " + " | ".join(columns) + " |",
            "|" + "|".join(align) + "|",
            *("| " + " | ".join(r) + " |" for r in rows),
        ]

    lines = [
        *table(ROW_COLUMNS, [row_cells(r) for r in report["rows"]]),
        "",
        *table(PROGRAM_COLUMNS, [program_cells(p) for p in report["programs"]]),
        "",
        _expected_note(report) + ".",
    ]
    return "\n".join(lines) + "\n"


def main(
    json_path: str | None = None,
    dry_run: bool = False,
    budget_s: float = DEFAULT_BUDGET_S,
    expected: str | None = None,
    console=None,
) -> dict:
    """Measure (``DRY_RUN`` or ``FULL`` settings), print the tables, write ``json_path``;
    returns the report. What ``rlvsim bench --gpu`` is meant to call. The budget counts
    from this call (importing JAX included)."""
    started = time.perf_counter()
    from rich.console import Console

    import rlvsim  # noqa: F401  (float64 on)

    console = console or Console(width=None if sys.stdout.isatty() else 200)
    with console.status("GPU benchmark ...") as status:
        report = measure(DRY_RUN if dry_run else FULL, budget_s, expected, status.update, started)
    print_report(report, console)
    if json_path is not None:
        write_report(report, json_path, console)
    return report


def cli(argv: Sequence[str] | None = None) -> int:
    """``python -m benchmarks.gpu``; exit status 1 if a row failed (skipped rows do not count)."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.gpu", description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON to FILE")
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="tiny batches and runs on any device: checks the script, no numbers to quote",
    )
    parser.add_argument(
        "--budget-s", type=float, default=DEFAULT_BUDGET_S, help="stop starting rows after this many seconds"
    )
    parser.add_argument(
        "--expected",
        metavar="DEVICE",
        help="the expected figures for this device's data-sheet peaks (with --markdown: from the report's "
        f"counts): {', '.join(p.name for p in DEVICE_PEAKS)}",
    )
    parser.add_argument("--markdown", metavar="REPORT", help="print an existing JSON report's tables as Markdown")
    args = parser.parse_args(argv)
    if args.expected is not None and device_peaks(args.expected) is None:
        parser.error(f"--expected {args.expected!r}: known: {', '.join(p.name for p in DEVICE_PEAKS)}")
    if args.markdown:
        report = json.loads(Path(args.markdown).read_text())
        print(markdown(report if args.expected is None else with_expected(report, args.expected)), end="")
        return 0
    report = main(args.json, args.dry_run, args.budget_s, args.expected)
    return 1 if any(r["status"] == "error" for r in report["rows"]) else 0


if __name__ == "__main__":
    sys.exit(cli())

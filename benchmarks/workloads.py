"""The benchmark workloads. Each returns a dict of plain numbers (SI, seconds).

Every workload is meant to run in a process of its own (``benchmarks.harness`` does
that), so that its peak memory is its own and no compilation is shared between them.
Timings are wall-clock (``time.perf_counter``) around ``jax.block_until_ready``, best
of ``repeats`` where there are repeats; compilation is timed apart (``first_call_s``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import REPO_ROOT, scenario_with

PAPER_DURATION_S = 25.0  # s, the paper's runs


def _timed(fn, *args, repeats: int = 1):
    """(first call s, best of ``repeats`` later calls s, last result)."""
    import jax

    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best, out


# ----------------------------------------------------------------------------- (a) the plant alone
def _plant_integrator(n_steps: int, dt: float):
    """A jitted function ``(p, x0, u) -> x`` running ``n_steps`` RK4 steps in a ``lax.scan``."""
    import jax
    import jax.numpy as jnp

    from rlvsim.sim.integrators import rk4_step

    def integrate(p, x0, u):
        def body(x, k):
            x_new, _ = rk4_step(k * dt, x, u, p, dt)
            return x_new, None

        x, _ = jax.lax.scan(body, x0, jnp.arange(n_steps, dtype=float))
        return x

    return integrate


def _batched_states(x0, batch: int, seed: int = 0, rate_std: float = 0.01):
    """``batch`` copies of ``x0`` whose body rates differ by N(0, rate_std) rad/s."""
    import jax.numpy as jnp

    from rlvsim._pytree import replace

    rng = np.random.default_rng(seed)
    tile = lambda a: jnp.broadcast_to(a, (batch, *jnp.shape(a)))  # noqa: E731
    rates = np.asarray(x0.omega_BI_B)[None, :] + rng.normal(0.0, rate_std, (batch, 3))
    return replace(
        x0,
        position_I=tile(x0.position_I),
        velocity_I=tile(x0.velocity_I),
        q_BI=tile(x0.q_BI),
        omega_BI_B=jnp.asarray(rates),
        deflection=tile(x0.deflection),
    )


def plant_steps(
    scenario: str | Path = "case1",
    n_steps: int = 5000,
    batch: int | None = None,
    repeats: int = 3,
    precision: str = "float64",
) -> dict:
    """RK4 at the scenario's step on its plant (``plant_params()``, perturbed), no controller,
    deflections held at their initial values. ``batch``: ``jax.vmap`` over that many
    initial states (body rates spread by 0.01 rad/s). Returns steps per second (single)
    or run-steps per second and the cost of one run-step (batched). ``precision``: the
    arithmetic (``rlvsim.sim.precision``), the inputs cast and the program traced in it."""
    from rlvsim.sim.precision import arithmetic

    with arithmetic(precision):
        return {**_plant_steps(scenario, n_steps, batch, repeats, precision), "precision": precision}


def _plant_steps(scenario, n_steps, batch, repeats, precision) -> dict:
    import jax

    from rlvsim.dynamics.rigid_body import plant_input
    from rlvsim.sim.precision import to_run

    sc = scenario_with(scenario)
    dt = sc.spec.simulation.step
    p, x0 = to_run((sc.plant_params(), sc.initial_state()), precision)
    u = plant_input(deflection_command=x0.deflection)
    integrate = _plant_integrator(n_steps, dt)
    if batch is None:
        fn = jax.jit(integrate)
        first, best, x = _timed(fn, p, x0, u, repeats=repeats)
        finite = bool(np.all(np.isfinite(np.asarray(x.q_BI))))
        return {
            "scenario": sc.name,
            "earth_model": sc.spec.earth.model,
            "step_s": dt,
            "n_steps": n_steps,
            "first_call_s": first,
            "wall_s": best,
            "steps_per_s": n_steps / best,
            "finite": finite,
        }
    xb = to_run(_batched_states(x0, batch), precision)
    fn = jax.jit(jax.vmap(integrate, in_axes=(None, 0, None)))
    first, best, x = _timed(fn, p, xb, u, repeats=repeats)
    finite = bool(np.all(np.isfinite(np.asarray(x.q_BI))))
    run_steps = batch * n_steps
    return {
        "scenario": sc.name,
        "earth_model": sc.spec.earth.model,
        "step_s": dt,
        "n_steps": n_steps,
        "batch": batch,
        "first_call_s": first,
        "wall_s": best,
        "run_steps_per_s": run_steps / best,
        "us_per_run_step": best / run_steps * 1e6,
        "finite": finite,
    }


# ----------------------------------------------------------------------------- (b) one closed-loop run
def closed_loop_inputs(scenario, controller: str = "cafhc"):
    """The ``ClosedLoop`` that ``rlvsim.simulate`` flies for a closed-loop scenario
    (``rlvsim.sim.prepare.prepare``)."""
    from rlvsim.sim.prepare import prepare

    return prepare(scenario, controller)


def _fuzzy_sets(loop):
    sets = getattr(loop.cparams, "sets", None)
    return None if sets is None else int(sets.centres.shape[-1])


def closed_loop_warm(
    scenario: str = "case1", controller: str = "cafhc", duration_s: float | None = None, repeats: int = 2
) -> dict:
    """One closed-loop run through the one loop (``rlvsim.sim.closed_loop.run``): the first
    call (trace, compile, run) and the best of ``repeats`` warm calls."""
    from rlvsim.sim.closed_loop import run as run_loop

    sc = scenario_with(scenario, duration_s)
    loop = closed_loop_inputs(sc, controller)
    spec = loop.spec

    def run():
        return run_loop(loop)

    first, best, carry = _timed(run, repeats=repeats)
    duration = sc.spec.simulation.duration
    n_samples = spec.n_blocks * spec.save_every
    return {
        "scenario": sc.name,
        "controller": controller,
        "duration_s": duration,
        "sample_rate_hz": 1.0 / spec.dt_sample,
        "plant_substeps": spec.substeps,
        "fuzzy_sets_per_input": _fuzzy_sets(loop),
        "completed": int(carry.status) == 0,
        "first_call_s": first,
        "wall_s": best,
        "samples_per_s": n_samples / best,
        "realtime_factor": duration / best,
        "wall_25s_s": best * PAPER_DURATION_S / duration,
    }


#: (scenario, controller, realism level of reentry-v1 or None) flown by ``compile_time``
COMPILE_CASES = (
    ("case2", "cafhc", None),
    ("case2", "pid", None),
    ("winged_cone_descent", "pid", None),
    ("case2", "cafhc", "flight"),
)


def _scenario_at_level(scenario: str, level: str, duration_s: float | None):
    """``scenario`` with the non-ideal components of reentry-v1's ``level`` (the scenario of
    the suite's entry that flies it)."""
    from rlvsim.campaign.spec import campaign_from_dict
    from rlvsim.campaign.suite import load_suite

    suite = load_suite("reentry-v1")
    entry = next(e for e in suite.spec.entry if e.name == scenario)
    data = suite.campaign_dict(entry, level, ["pid"])
    if duration_s is not None:
        data["campaign"]["duration"] = {"value": float(duration_s), "unit": "s"}
        data["output"]["metrics_start"] = {"value": 0.0, "unit": "s"}  # inside any run; not used here
    return campaign_from_dict(data, base_dir=None, source=f"reentry-v1: {scenario} at {level}").scenario


def compile_time(cases=COMPILE_CASES, duration_s: float = 5.0, repeats: int = 5) -> dict:
    """Where a first run's time goes, case by case, in this one process: ``prepare`` (the
    controller's design, trim), tracing and lowering the whole run to StableHLO
    (``lower_s``, and the program's size in lines), XLA's compilation (``compile_s``),
    and the compiled run, best of ``repeats`` (``run_s``). The persistent compilation
    cache is not used. A compiled run is the cost that a test suite, a suite's first
    chunk and a cold ``rlvsim run`` pay for each distinct program."""
    import jax

    from rlvsim._pytree import replace
    from rlvsim.sim.closed_loop import run as run_loop

    rows = []
    for scenario, controller, level in cases:
        sc = scenario_with(scenario, duration_s) if level is None else _scenario_at_level(scenario, level, duration_s)
        t0 = time.perf_counter()
        loop = replace(closed_loop_inputs(sc, controller), meta=None)
        t1 = time.perf_counter()
        lowered = jax.jit(run_loop).lower(loop)
        t2 = time.perf_counter()
        compiled = lowered.compile()
        t3 = time.perf_counter()
        best, status = np.inf, None
        for _ in range(repeats):
            t4 = time.perf_counter()
            status = jax.block_until_ready(compiled(loop)).status
            best = min(best, time.perf_counter() - t4)
        rows.append(
            {
                "scenario": scenario,
                "controller": controller,
                "level": level or "ideal",
                "completed": int(status) == 0,
                "prepare_s": t1 - t0,
                "lower_s": t2 - t1,
                "stablehlo_lines": len(lowered.as_text().splitlines()),
                "compile_s": t3 - t2,
                "run_s": best,
            }
        )
    return {"duration_s": duration_s, "repeats": repeats, "cases": rows}


def _tracking_cost(loop):
    """``cparams -> ISE`` of the flight's tracking error (rad^2 s), a function for ``jax.grad``."""
    import jax.numpy as jnp

    from rlvsim._pytree import replace
    from rlvsim.sim.closed_loop import run as run_loop

    dt = loop.spec.save_every * loop.spec.dt_sample

    def cost(cparams):
        rec = run_loop(replace(loop, cparams=cparams))
        return jnp.sum(rec.info["error"][:-1] ** 2) * dt

    return cost


def memory_bytes(compiled) -> int | None:
    """XLA's memory for a compiled program: temporaries + arguments + outputs (bytes)."""
    stats = compiled.memory_analysis()
    if stats is None:
        return None
    return int(stats.temp_size_in_bytes + stats.argument_size_in_bytes + stats.output_size_in_bytes)


def _memory_mib(compiled) -> float | None:
    b = memory_bytes(compiled)
    return None if b is None else b / 2**20


def gradient_horizon(
    scenario: str = "case2",
    controller: str = "pid",
    horizons=(1.0, 5.0, 25.0),
    plain_up_to_s: float = 1.0,
    reverse_only: tuple = (("cafhc", (1.0,)),),
) -> dict:
    """The gradient of a whole run (the tracking error's ISE with respect to every number
    of the controller's parameters) against the horizon, in the two modes that tuning uses
    (``rlvsim.tune.problem``): reverse mode (``jax.grad``) with the loop checkpointed
    (``prepare(..., checkpoint=True)``) and, up to ``plain_up_to_s``, without (every
    sample's residuals stored); and forward mode (``jax.jacfwd``: one tangent per number,
    no checkpoints). ``reverse_only``: further ``(controller, horizons)`` in reverse mode,
    checkpointed (CAFHC, the law tuning differentiates in reverse mode, has too many
    numbers for forward mode).

    Per row: the gradient's XLA compile time and its ratio to two forward programs, each
    compiled in the same process just before: ``compile_ratio``, to the same cost without
    its derivative (the plain loop, reduced to the ISE); ``compile_ratio_to_run``, to the
    forward loop as ``rlvsim run`` and campaigns compile it (``closed_loop.run``, every
    record kept), issue 19's "forward compile time". Then the gradient's run time and its
    ratio to the cost's forward run, and the memory XLA assigns to each program
    (``memory_analysis``: temporaries, arguments and outputs)."""
    import jax
    import jax.numpy as jnp

    from rlvsim._pytree import replace
    from rlvsim.sim.closed_loop import run as run_loop

    def timed(f, x):
        t0 = time.perf_counter()
        compiled = jax.jit(f).lower(x).compile()
        t1 = time.perf_counter()
        jax.block_until_ready(compiled(x))
        t2 = time.perf_counter()
        out = jax.block_until_ready(compiled(x))
        t3 = time.perf_counter()
        return compiled, t1 - t0, min(t2 - t1, t3 - t2), out

    plan = [(controller, h, True) for h in horizons] + [(c, h, False) for c, hs in reverse_only for h in hs]
    rows = []
    for ctrl, horizon, both_modes in plan:
        sc = scenario_with(scenario, horizon)
        base = replace(closed_loop_inputs(sc, ctrl), meta=None)
        leaves, tree = jax.tree_util.tree_flatten(base.cparams)
        floating = [i for i, v in enumerate(leaves) if jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating)]
        sizes = [int(np.size(leaves[i])) for i in floating]
        x0 = jnp.concatenate([jnp.ravel(jnp.asarray(leaves[i], dtype=float)) for i in floating])

        def of_vector(loop, leaves=leaves, tree=tree, floating=floating, sizes=sizes):
            """The loop's cost as a function of the vector of its controller's numbers."""
            cost = _tracking_cost(loop)

            def of_x(x):
                new, k = list(leaves), 0
                for i, n in zip(floating, sizes, strict=True):
                    new[i] = x[k : k + n].reshape(np.shape(leaves[i]))
                    k += n
                return cost(jax.tree_util.tree_unflatten(tree, new))

            return of_x

        plain = replace(base, checkpoint=False)
        t0 = time.perf_counter()
        jax.jit(run_loop).lower(plain).compile()
        run_compile = time.perf_counter() - t0
        fwd, fwd_compile, fwd_run, _ = timed(of_vector(plain), x0)
        variants = [("reverse", True)]
        if both_modes:
            variants += [*([("reverse", False)] if horizon <= plain_up_to_s else []), ("forward", False)]
        for mode, checkpoint in variants:
            cost_x = of_vector(replace(base, checkpoint=checkpoint))
            grad_f = jax.grad(cost_x) if mode == "reverse" else jax.jacfwd(cost_x)
            grad, compile_s, run_s, g = timed(grad_f, x0)
            rows.append(
                {
                    "controller": ctrl,
                    "horizon_s": horizon,
                    "mode": mode,
                    "checkpoint": checkpoint,
                    "numbers": int(x0.size),
                    "forward_compile_s": fwd_compile,
                    "run_compile_s": run_compile,
                    "gradient_compile_s": compile_s,
                    "compile_ratio": compile_s / fwd_compile,
                    "compile_ratio_to_run": compile_s / run_compile,
                    "forward_run_s": fwd_run,
                    "gradient_run_s": run_s,
                    "run_ratio": run_s / fwd_run,
                    "forward_memory_mib": _memory_mib(fwd),
                    "gradient_memory_mib": _memory_mib(grad),
                    "finite": bool(np.all(np.isfinite(np.asarray(g)))),
                }
            )
    return {"scenario": scenario, "controller": controller, "cost": "ISE of the tracking error", "rows": rows}


BASELINES = ("ndi", "smc", "backstepping", "pid", "lqr")


def baselines_warm(
    scenario: str = "case1", controllers=BASELINES, duration_s: float | None = None, repeats: int = 5
) -> dict:
    """CAFHC and each baseline controller (docs/baselines.md), side by side in this one
    process: each one's first call of ``run_loop``, then ``repeats`` rounds that call
    every controller once in turn (interleaved, so a change in the machine's load falls
    on all alike), the best wall time (``wall_s``) and the best CPU time of the process
    (``cpu_s``, ``time.process_time``: less sensitive to other processes on a shared
    machine) per controller, and each one's ratio to CAFHC's (``ratio_to_cafhc``,
    ``cpu_ratio_to_cafhc``; below 1: faster)."""
    import jax

    from rlvsim.sim.closed_loop import run as run_loop

    sc = scenario_with(scenario, duration_s)
    calls, runs = {}, {}
    for name in ("cafhc", *controllers):
        loop = closed_loop_inputs(sc, name)

        def run(loop=loop):
            return run_loop(loop)

        t0 = time.perf_counter()
        carry = jax.block_until_ready(run())
        calls[name] = run
        runs[name] = {
            "first_call_s": time.perf_counter() - t0,
            "wall_s": np.inf,
            "cpu_s": np.inf,
            "completed": int(carry.status) == 0,
        }
    for _ in range(repeats):
        for name, run in calls.items():
            c0, t0 = time.process_time(), time.perf_counter()
            jax.block_until_ready(run())
            runs[name]["wall_s"] = min(runs[name]["wall_s"], time.perf_counter() - t0)
            runs[name]["cpu_s"] = min(runs[name]["cpu_s"], time.process_time() - c0)
    duration = sc.spec.simulation.duration
    for r in runs.values():
        r["wall_25s_s"] = r["wall_s"] * PAPER_DURATION_S / duration
        r["ratio_to_cafhc"] = r["wall_s"] / runs["cafhc"]["wall_s"]
        r["cpu_ratio_to_cafhc"] = r["cpu_s"] / runs["cafhc"]["cpu_s"]
    others = [r for n, r in runs.items() if n != "cafhc"]
    return {
        "scenario": sc.name,
        "duration_s": duration,
        "repeats": repeats,
        "controllers": runs,
        "slowest_ratio_to_cafhc": max(r["ratio_to_cafhc"] for r in others),
        "slowest_cpu_ratio_to_cafhc": max(r["cpu_ratio_to_cafhc"] for r in others),
    }


def _rlvsim_command() -> list[str]:
    """The ``rlvsim`` console script of this interpreter's environment (or its equivalent)."""
    script = Path(sys.executable).with_name("rlvsim")
    if script.is_file():
        return [str(script)]
    found = shutil.which("rlvsim")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from rlvsim.cli import app; sys.argv[0] = 'rlvsim'; app()"]


_PHASES_MARK = "@@RLVSIM-PHASES@@"
_PHASES_CHILD = """
import json, sys, time
t0 = time.perf_counter()
import rlvsim
from rlvsim._cache import enable_compilation_cache
enable_compilation_cache()
t_import = time.perf_counter()
import jax.monitoring
events = {}  # JAX's own timings of the first call: tracing, lowering, compilation or cache load
jax.monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: events.__setitem__(name, events.get(name, 0.0) + secs) if len(calls) == 0 else None
)
calls = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter()
    result = rlvsim.simulate(sys.argv[1], sys.argv[3])  # the first call imports what it needs
    calls.append(time.perf_counter() - t)
    assert result.status == 0, result.status
print(sys.argv[4] + json.dumps({"import_rlvsim_s": t_import - t0, "calls_s": calls, "events": events}), flush=True)
"""
#: the first call's phases that JAX times (``jax.monitoring``), by the name the report gives them
_FIRST_CALL_EVENTS = {
    "trace_s": "/jax/core/compile/jaxpr_trace_duration",
    "lower_s": "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "compile_or_load_s": "/jax/core/compile/backend_compile_duration",
    "cache_load_s": "/jax/compilation_cache/cache_retrieval_time_sec",
}


def _first_and_warm_calls(target: str, controller: str, env: dict, timeout_s: float, calls: int = 3) -> dict:
    """``rlvsim.simulate(target, controller)`` called ``calls`` times in a fresh process
    (the persistent cache of ``env``): its imports, the first call and the warm ones."""
    return _marked_child(
        [sys.executable, "-c", _PHASES_CHILD, target, str(calls), controller, _PHASES_MARK],
        _PHASES_MARK,
        "simulate in a fresh process",
        env=env,
        timeout_s=timeout_s,
    )


def _marked_child(cmd: list[str], mark: str, what: str, timeout_s: float, **popen) -> dict:
    """Run ``cmd`` and return the JSON of its stdout line that starts with ``mark``; a child
    that prints none fails, naming ``what`` with its exit status and its last output."""
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, **popen)
    for line in proc.stdout.splitlines():
        if line.startswith(mark):
            return json.loads(line[len(mark) :])
    raise RuntimeError(f"{what}: exit status {proc.returncode}: {(proc.stderr or proc.stdout)[-2000:]}")


def closed_loop_cold(
    scenario: str = "case1",
    duration_s: float | None = None,
    timeout_s: float = 600.0,
    controller: str = "cafhc",
    processes: int = 3,
) -> dict:
    """``rlvsim run SCENARIO --out TMP`` in a fresh process, end to end (import, load,
    compile, run, NetCDF and figures), twice: with an empty persistent compilation cache
    and with the cache the first run left. The cache folder is passed as
    ``RLVSIM_CACHE_DIR`` and also as ``JAX_COMPILATION_CACHE_DIR``, JAX's own setting.

    Then, with that warm cache, ``processes`` fresh processes each call
    ``rlvsim.simulate(SCENARIO, controller)`` three times: ``first_call_s`` is the first
    call (the median over the processes; the modules it imports on first use included),
    ``warm_call_s`` the best later one, and ``first_to_warm`` their ratio, the issue's
    cold-start measure (at most 3); ``import rlvsim`` (JAX included) before the first call
    is timed apart (``import_rlvsim_s``)."""
    import resource

    with tempfile.TemporaryDirectory(prefix="rlvsim-bench-") as tmp:
        tmp = Path(tmp)
        target = scenario
        if duration_s is not None:  # a shortened copy of the scenario
            from rlvsim.config import load_toml
            from rlvsim.scenario import resolve_scenario_path

            src = resolve_scenario_path(scenario)
            data = load_toml(src)
            data["simulation"]["duration"] = {"value": float(duration_s), "unit": "s"}
            vehicle = data["scenario"]["vehicle"]
            if vehicle.endswith(".toml"):
                data["scenario"]["vehicle"] = str((src.parent / vehicle).resolve())
            target = str(tmp / f"{Path(src).stem}.toml")
            Path(target).write_text(_toml_dumps(data))
        cache = tmp / "jax-cache"
        cache.mkdir()
        env = dict(os.environ, RLVSIM_CACHE_DIR=str(cache), JAX_COMPILATION_CACHE_DIR=str(cache))
        runs = {}
        for label in ("empty_cache", "warm_cache"):
            out = tmp / f"out-{label}"
            t0 = time.perf_counter()
            proc = subprocess.run(
                [*_rlvsim_command(), "run", target, "--out", str(out)],
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout_s,
            )
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"rlvsim run failed ({proc.returncode}): {proc.stderr[-2000:]}")
            runs[label] = {
                "wall_s": wall,
                "cache_files_after": sum(1 for f in cache.rglob("*") if f.is_file()),
                "outputs": sorted(f.name for f in out.iterdir()),
            }
        phases = [_first_and_warm_calls(target, controller, env, timeout_s) for _ in range(processes)]
        child_peak_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    firsts = sorted(ph["calls_s"][0] for ph in phases)
    warm = min(min(ph["calls_s"][1:]) for ph in phases)
    result = {
        "controller": controller,
        "first_call_s": float(np.median(firsts)),
        "first_calls_s": firsts,
        "warm_call_s": warm,
        "first_to_warm": float(np.median(firsts)) / warm,
        "import_rlvsim_s": float(np.median([ph["import_rlvsim_s"] for ph in phases])),
        # where the first call's time goes (medians over the processes): JAX's phases, of
        # which ``cache_load_s`` is part of ``compile_or_load_s``; the warm call's work; the
        # rest (Python: modules imported on first use, validation, set-up, the result)
        "first_call_phases_s": {
            **{k: float(np.median([ph["events"].get(e, 0.0) for ph in phases])) for k, e in _FIRST_CALL_EVENTS.items()},
            "warm_call_s": warm,
        },
        "command_warm_cache_to_warm_call": runs["warm_cache"]["wall_s"] / warm,
        "scenario": scenario,
        "duration_s": duration_s if duration_s is not None else PAPER_DURATION_S,
        "command": "rlvsim run SCENARIO --out DIR",
        "child_peak_rss_mib": child_peak_mib,
    }
    for label, r in runs.items():
        result[f"{label}_wall_s"] = r["wall_s"]
        result[f"{label}_cache_files_after"] = r["cache_files_after"]
    result["outputs"] = runs["warm_cache"]["outputs"]
    result["cache_speedup"] = runs["empty_cache"]["wall_s"] / runs["warm_cache"]["wall_s"]
    ph = result["first_call_phases_s"]
    ph["rest_s"] = result["first_call_s"] - ph["trace_s"] - ph["lower_s"] - ph["compile_or_load_s"] - warm
    return result


def _toml_dumps(data: dict) -> str:
    """Minimal TOML writer for scenario data (tables of scalars, lists and inline unit tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    lines = []

    def table(prefix, d):
        scalars = {k: v for k, v in d.items() if not (isinstance(v, dict) and not _is_quantity(v))}
        subtables = {k: v for k, v in d.items() if isinstance(v, dict) and not _is_quantity(v)}
        if prefix and scalars:
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in subtables.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines) + "\n"


def _is_quantity(d: dict) -> bool:
    return set(d) <= {"value", "unit"} and "value" in d


# ----------------------------------------------------------------------------- (c) campaign throughput
def campaign_throughput(
    batch_sizes=(1, 4, 16, 64, 256, 1024, 4096),
    duration_s: float = 0.2,
    scenario: str = "case2",
    controller: str = "cafhc",
    seed: int = 0,
    repeats: int = 2,
    precision: str = "float64",
) -> dict:
    """Closed-loop runs per minute of the paper's case 2 at several batch sizes.

    Each batch is ``jax.jit(jax.vmap(...))`` of ``run_loop`` over batched plant
    parameters (``density_scale`` uniform in 0.9-1.1) and initial states (body rates
    spread by 0.01 rad/s), with the perturbed plant (``plant_params(True)``) and
    ``controller``. The runs last ``duration_s``; runs per minute are scaled to the
    paper's 25-s runs (cost proportional to the number of samples: the loop is a fixed
    number of operations per sample). Compilation is timed apart (``first_call_s``);
    the run time is the best of ``repeats`` compiled calls. ``precision``: the arithmetic
    of the flight (``rlvsim.sim.precision``): the loop is prepared in float64, then its
    inputs are cast and the batch traced and flown in ``precision``.
    """
    from rlvsim.sim.precision import arithmetic

    sc = scenario_with(scenario, duration_s)
    loop = closed_loop_inputs(sc, controller)
    if loop.realism is not None:
        raise ValueError("campaign_throughput: scenarios with non-ideal components are not batched here")
    with arithmetic(precision):
        out = _campaign_batches(sc, loop, batch_sizes, duration_s, seed, repeats, precision)
    return {"controller": controller, "precision": precision, **out}


def campaign_run(loop):
    """``one(density_scale, x_init) -> (status, attitude (n, 3))``: one run of the campaign
    program of ``loop`` (already in its precision), with that air density scale and
    initial state; ``jax.vmap`` it for a batch (``campaign_inputs``)."""
    import jax.numpy as jnp

    from rlvsim._pytree import replace
    from rlvsim.sim.closed_loop import run as run_loop

    def one(density_scale, x_init):
        rec = run_loop(replace(loop, plant=replace(loop.plant, density_scale=density_scale), x0=x_init))
        meas = rec.outputs
        return rec.status, jnp.stack([meas.roll, meas.pitch, meas.yaw], axis=-1)

    return one


def campaign_inputs(x0, batch: int, precision: str, seed: int = 0) -> tuple:
    """The batch's inputs of ``campaign_run``: density scales uniform in 0.9-1.1 and initial
    states whose body rates are spread by 0.01 rad/s, in ``precision``."""
    import jax.numpy as jnp

    from rlvsim.sim.precision import to_run

    rng = np.random.default_rng(seed)
    scales = jnp.asarray(to_run(rng.uniform(0.9, 1.1, batch), precision))
    return scales, to_run(_batched_states(x0, batch, seed=seed + 1), precision)


def _campaign_batches(sc, loop, batch_sizes, duration_s, seed, repeats, precision) -> dict:
    import jax

    from rlvsim.sim.precision import to_run

    loop = to_run(loop, precision)
    spec = loop.spec
    fn = jax.jit(jax.vmap(campaign_run(loop)))
    n_samples = spec.n_blocks * spec.save_every
    rows = []
    for batch in batch_sizes:
        scales, xb = campaign_inputs(loop.x0, batch, precision, seed)
        first, best, (status, _att) = _timed(fn, scales, xb, repeats=repeats)
        runs_per_s_25 = batch / best * (duration_s / PAPER_DURATION_S)
        rows.append(
            {
                "batch": batch,
                "first_call_s": first,
                "wall_s": best,
                "completed": int(np.sum(np.asarray(status) == 0)),
                "run_samples_per_s": batch * n_samples / best,
                "runs_per_min_25s": 60.0 * runs_per_s_25,
            }
        )
    return {
        "scenario": sc.name,
        "duration_s": duration_s,
        "scaled_to_s": PAPER_DURATION_S,
        "note": f"runs of {duration_s:g} s timed, runs per minute scaled to {PAPER_DURATION_S:g}-s runs",
        "batches": rows,
        "best_runs_per_min_25s": max(r["runs_per_min_25s"] for r in rows),
    }


# ----------------------------------------------------------------------------- float32 against float64
def float32_against_float64(
    controllers=("cafhc", "pid"),
    batch: int = 64,
    duration_s: float = 0.2,
    repeats: int = 2,
    nesc_cases: int | None = None,
    paper_duration_s: float | None = None,
) -> dict:
    """The float32 mode against float64 (docs/precision.md), in one process.

    Speed: the case-2 campaign batch (``campaign_throughput``, ``batch`` runs of
    ``duration_s`` scaled to 25 s) of each controller in both arithmetics, and the ratio
    float32 / float64 of runs per minute. Accuracy (``benchmarks.precision_accuracy``): the
    paper's cases 1 and 2 with CAFHC and PID (``paper_duration_s``, default their 25 s),
    the largest relative difference of each workbench metric; and the NESC check cases
    (round Earth, where a file refuses float32; all of them, or the first ``nesc_cases``),
    the variables within the NASA tools' spread in each arithmetic."""
    from benchmarks.precision_accuracy import nesc_cases as nesc_accuracy
    from benchmarks.precision_accuracy import paper_metrics
    from rlvsim.verify.reference import ALL_CASES

    speed = []
    for controller in controllers:
        rates = {}
        for precision in ("float64", "float32"):
            r = campaign_throughput([batch], duration_s, controller=controller, repeats=repeats, precision=precision)
            (row,) = r["batches"]
            if row["completed"] != batch:
                raise RuntimeError(f"{controller} in {precision}: {batch - row['completed']} runs failed")
            rates[precision] = row["runs_per_min_25s"]
        speed.append(
            {
                "controller": controller,
                "batch": batch,
                "float64_runs_per_min_25s": rates["float64"],
                "float32_runs_per_min_25s": rates["float32"],
                "float32_to_float64": rates["float32"] / rates["float64"],
            }
        )
    paper = paper_metrics(paper_duration_s)
    nesc = nesc_accuracy(ALL_CASES if nesc_cases is None else ALL_CASES[:nesc_cases]) if nesc_cases != 0 else {}
    return {
        "duration_s": duration_s,
        "scaled_to_s": PAPER_DURATION_S,
        "speed": speed,
        "paper_duration_s": paper_duration_s if paper_duration_s is not None else PAPER_DURATION_S,
        "paper_metrics": paper,
        "paper_largest_relative_difference": max(r["max_relative_difference"] for r in paper),
        "nesc": {
            case: {p: {k: v for k, v in rows[p].items() if k in ("status", "within", "compared")} for p in rows}
            | {"altitude_ft_difference": rows.get("max_abs_difference", {}).get("altitudeMsl_ft")}
            for case, rows in nesc.items()
        },
    }


# ----------------------------------------------------------------------------- (d) against an older version
_ALONGSIDE_MARK = "@@RLVSIM-ALONGSIDE@@"
_ALONGSIDE_CHILD = """
import json, os, sys
os.sched_setaffinity(0, {int(sys.argv[2])})  # one core: runs per minute per core
import rlvsim
from benchmarks.workloads import campaign_throughput
r = campaign_throughput(**json.loads(sys.argv[1]))
r["rlvsim_file"] = rlvsim.__file__
print(sys.argv[3] + json.dumps(r), flush=True)
"""


def alongside_python(checkout: Path) -> str:
    """The interpreter of the version in ``checkout``: its ``.venv`` if it has one (the
    version installed in an environment of its own), else this one with the checkout's
    ``src`` first on the path."""
    venv = checkout / ".venv" / "bin" / "python"
    return str(venv) if venv.is_file() else sys.executable


def _alongside_run(checkout: Path, python: str, kwargs: dict, cpu: int, timeout_s: float) -> dict:
    """``campaign_throughput(**kwargs)`` of the version in ``checkout`` run by ``python``,
    in a fresh process pinned to ``cpu``, with that version's own ``benchmarks``."""
    path = [str(checkout)] + ([] if python != sys.executable else [str(checkout / "src")])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    return _marked_child(
        [python, "-c", _ALONGSIDE_CHILD, json.dumps(kwargs), str(cpu), _ALONGSIDE_MARK],
        _ALONGSIDE_MARK,
        str(checkout),
        timeout_s=timeout_s,
        cwd=checkout,
        env=env,
    )


def _checkout_commit(checkout: Path) -> str | None:
    proc = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], capture_output=True, text=True)
    return proc.stdout.strip() or None if proc.returncode == 0 else None


def campaign_alongside(
    checkout: str | None = None,
    controllers=("cafhc", "pid"),
    batch_sizes=(16, 32, 64, 128, 256, 1024),
    duration_s: float = 0.2,
    repeats: int = 2,
    rounds: int = 2,
    float32: bool = True,
    timeout_s: float = 1800.0,
) -> dict:
    """Batched runs per minute per core of the case-2 campaigns (``campaign_throughput``:
    ``jit(vmap(run))``, runs of ``duration_s`` scaled to 25 s), this version against the
    one in ``checkout`` (default ``$RLVSIM_BENCH_ALONGSIDE``: a checkout of the older
    commit, with that version installed in its ``.venv``), side by side: ``rounds`` rounds,
    each flying every controller in the other version's process and then in this one's,
    every process pinned to one core. Each version's figure is its best batch's best round;
    ``ratio`` is this version's over the other's, in float64. With ``float32``, this
    version also flies the batches in float32 (``ratio_float32``, against the other's
    float64)."""
    checkout = checkout or os.environ.get("RLVSIM_BENCH_ALONGSIDE")
    if not checkout:
        return {"skipped": "no older version given: --alongside DIR or RLVSIM_BENCH_ALONGSIDE (docs/benchmarks.md)"}
    other = Path(checkout).resolve()
    if not (other / "benchmarks" / "workloads.py").is_file():
        raise ValueError(f"--alongside {other}: not an rlvsim checkout (no benchmarks/workloads.py)")
    here = REPO_ROOT
    cpu = min(os.sched_getaffinity(0))
    base = {"batch_sizes": list(batch_sizes), "duration_s": duration_s, "repeats": repeats}
    best: dict[tuple[str, str, str], dict] = {}
    files: dict[str, str] = {}
    for _ in range(rounds):
        for version, root, python in (("alongside", other, alongside_python(other)), ("this", here, sys.executable)):
            for controller in controllers:
                precisions = ("float64", "float32") if version == "this" and float32 else ("float64",)
                for precision in precisions:
                    kwargs = {**base, "controller": controller}
                    if precision != "float64":
                        kwargs["precision"] = precision
                    r = _alongside_run(root, python, kwargs, cpu, timeout_s)
                    files[version] = r["rlvsim_file"]
                    top = max(r["batches"], key=lambda b: b["runs_per_min_25s"])
                    if top["completed"] != top["batch"]:
                        raise RuntimeError(f"{version} {controller}: {top['batch'] - top['completed']} runs failed")
                    key = (version, controller, precision)
                    if key not in best or top["runs_per_min_25s"] > best[key]["runs_per_min_25s"]:
                        best[key] = top
    rows = []
    for controller in controllers:
        old = best[("alongside", controller, "float64")]
        new = best[("this", controller, "float64")]
        row = {
            "controller": controller,
            "alongside_runs_per_min_25s": old["runs_per_min_25s"],
            "alongside_best_batch": old["batch"],
            "runs_per_min_25s": new["runs_per_min_25s"],
            "best_batch": new["batch"],
            "ratio": new["runs_per_min_25s"] / old["runs_per_min_25s"],
        }
        f32 = best.get(("this", controller, "float32"))
        if f32 is not None:
            row |= {
                "float32_runs_per_min_25s": f32["runs_per_min_25s"],
                "float32_best_batch": f32["batch"],
                "ratio_float32": f32["runs_per_min_25s"] / old["runs_per_min_25s"],
            }
        rows.append(row)
    return {
        "alongside_checkout": str(other),
        "alongside_commit": _checkout_commit(other),
        "alongside_rlvsim": files.get("alongside"),
        "this_rlvsim": files.get("this"),
        "cpu": cpu,
        "duration_s": duration_s,
        "scaled_to_s": PAPER_DURATION_S,
        "rounds": rounds,
        "batch_sizes": list(batch_sizes),
        "controllers": rows,
    }


def _tree_rss_mib(pid: int) -> float:
    """Resident memory of a process and all its descendants (MiB)."""
    import psutil

    try:
        proc = psutil.Process(pid)
        procs = [proc, *proc.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0.0
    total = 0
    for q in procs:
        try:
            total += q.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total / 2**20


def campaign_both_cores(
    runs: int = 256, duration_s: float = 5.0, workers: int = 2, chunk_size: int = 64, campaign: str = "case2_dispersed"
) -> dict:
    """A real campaign through ``rlvsim.campaign``: case 2 with the shipped dispersions,
    ``workers`` local Dask worker processes (both cores), metrics only.

    A first, small campaign fills a fresh persistent compilation cache (the workers'
    compile time is reported apart); the measured campaign then runs ``runs`` runs of
    ``duration_s`` s into a new store. Runs per minute are scaled to 25-s runs. Memory:
    the peak, sampled every 0.1 s, of the summed resident memory of this process and
    its worker processes.
    """
    import threading

    from rlvsim.campaign.execute import run_campaign
    from rlvsim.campaign.spec import campaign_from_dict, resolve_campaign_path
    from rlvsim.config import load_toml

    path = resolve_campaign_path(campaign)
    data = load_toml(path)
    data["campaign"]["duration"] = {"value": float(duration_s), "unit": "s"}
    data["campaign"]["chunk_size"] = chunk_size
    data["output"] = {k: v for k, v in data.get("output", {}).items() if k != "history_interval"}
    data["output"]["metrics_start"] = {"value": 0.0, "unit": "s"}  # inside the shortened run
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["RLVSIM_CACHE_DIR"] = os.path.join(tmp, "cache")
        warm = campaign_from_dict(data, base_dir=path.parent, source=str(path), runs=workers * chunk_size)
        t0 = time.perf_counter()
        run_campaign(warm, os.path.join(tmp, "warm"), workers=workers, progress=False)
        warm_s = time.perf_counter() - t0
        c = campaign_from_dict(data, base_dir=path.parent, source=str(path), runs=runs)
        peak = [0.0]
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                peak[0] = max(peak[0], _tree_rss_mib(os.getpid()))
                stop.wait(0.1)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        t0 = time.perf_counter()
        summary = run_campaign(c, os.path.join(tmp, "store"), workers=workers, progress=False)
        wall = time.perf_counter() - t0
        stop.set()
        sampler.join()
        store_bytes = sum(f.stat().st_size for f in Path(tmp, "store").rglob("*") if f.is_file())
    runs_per_min = 60.0 * runs / wall * (duration_s / PAPER_DURATION_S)
    return {
        "campaign": campaign,
        "runs": runs,
        "duration_s": duration_s,
        "workers": workers,
        "chunk_size": chunk_size,
        "completed": summary.completed,
        "warm_up_s": warm_s,
        "wall_s": wall,
        "runs_per_min_25s": runs_per_min,
        "tree_peak_rss_mib": peak[0],
        "store_mib": store_bytes / 2**20,
        "note": f"{runs} runs of {duration_s:g} s on {workers} local Dask workers after a warm-up campaign; "
        f"runs per minute scaled to {PAPER_DURATION_S:g}-s runs; includes Dask start-up and writes",
    }


# ----------------------------------------------------------------------------- peers
def jsbsim_peer(n_steps: int = 20000, batch: int = 256, batch_steps: int = 1000, repeats: int = 3) -> dict:
    """JSBSim plant steps per second on ``benchmarks/scenarios/jsbsim_plant.toml`` next to
    rlvsim's plant on the same scenario (single run, and per run-step in a batch)."""
    from benchmarks.peers import jsbsim as peer

    sc = peer.load_benchmark_scenario()
    ic = peer.initial_condition_of(sc)
    jsb = peer.steps_per_second(ic, n_steps, dt=sc.spec.simulation.step, repeats=repeats)
    ours = plant_steps(peer.SCENARIO, n_steps=n_steps, repeats=repeats)
    ours_b = plant_steps(peer.SCENARIO, n_steps=batch_steps, batch=batch, repeats=max(1, repeats - 1))
    import jsbsim

    return {
        "peer": "JSBSim",
        "version": jsbsim.__version__,
        "scenario": sc.name,
        "integrator": "JSBSim Adams-Bashforth 4 (rlvsim: RK4)",
        "step_s": sc.spec.simulation.step,
        "n_steps": n_steps,
        "steps_per_s": jsb,
        "rlvsim_steps_per_s": ours["steps_per_s"],
        "rlvsim_batch": batch,
        "rlvsim_batched_run_steps_per_s": ours_b["run_steps_per_s"],
        "ratio_to_rlvsim": jsb / ours["steps_per_s"],
        "ratio_to_rlvsim_batched": jsb / ours_b["run_steps_per_s"],
    }


def python_peer(peer: str = "numpy_loop", duration_s: float = 2.0) -> dict:
    """A Python-loop peer (``numpy_loop`` or ``scipy_ivp``) on ``duration_s`` of case 1
    with CAFHC, scaled to the paper's 25 s."""
    from benchmarks.peers import numpy_loop, scipy_ivp

    module = {"numpy_loop": numpy_loop, "scipy_ivp": scipy_ivp}[peer]
    m = numpy_loop.Case1Model.from_scenario(scenario_with("case1"))
    rate, wall = module.samples_per_second(m, duration_s)
    return {
        "peer": peer,
        "scenario": "case1",
        "controller": "cafhc",
        "duration_s": duration_s,
        "scaled_to_s": PAPER_DURATION_S,
        "note": f"{duration_s:g} s of flight timed, scaled to {PAPER_DURATION_S:g} s",
        "wall_s": wall,
        "samples_per_s": rate,
        "wall_25s_s": wall * PAPER_DURATION_S / duration_s,
    }


#: the candidates of the suite's acceptance run
SUITE_CONTROLLERS = ("cafhc", "afhc", "ndi", "smc", "backstepping", "pid", "lqr", "examples/controllers/pd.py:PD")


LEDGER = "bench-ledger.json"


def _case_key(entry: str, level: str, without: str | None) -> str:
    return f"{entry}@{level}" + (f"-without-{without}" if without else "")


class _Ledger:
    """The wall time of each case of a long ``evaluate_suite``, kept in ``ROOT/bench-ledger.json``
    as each case completes, so that a measurement cut off (a machine given back, a session's
    end) resumes where it stopped and still adds up to the whole suite's time.

    Each resumed run is a segment. A case counts with the wall time it took in the segment
    that flew it whole: a store left unfinished by a cut-off segment is deleted on resuming,
    so the case is flown (and timed) again from its start. A segment counts from its start
    (plan, Dask cluster start-up) to its last completed case, less the time spent re-opening
    the stores of cases done before; so the total is the sum of the cases' wall times plus
    each segment's start-up. ``arguments`` must be the same in every segment."""

    def __init__(self, root: Path, arguments: dict):
        self.path = root / LEDGER
        if self.path.exists():
            self.data = json.loads(self.path.read_text())
            if self.data["arguments"] != arguments:
                raise ValueError(
                    f"{self.path}: made with arguments {self.data['arguments']}, not {arguments}; "
                    "resume with the same arguments or give another folder"
                )
        else:
            self.data = {"arguments": arguments, "cases": {}, "segments": []}
        from benchmarks.harness import machine_info

        m = machine_info()
        self.segment = {
            "started_utc": m["date_utc"],
            "commit": m["git_commit"],
            "cpu_model": m["cpu_model"],
            "usable_cores": m["usable_cores"],
            "counted_s": 0.0,
            "reopened_s": 0.0,
            "cases_flown": 0,
            "complete": False,
        }
        self.data["segments"].append(self.segment)
        self.t0 = time.perf_counter()
        for folder in ("stores", "ablation"):  # unfinished stores: flown again whole
            for store in sorted((root / folder).glob("*.zarr")) if (root / folder).is_dir() else ():
                if store.name[: -len(".zarr")] not in self.data["cases"]:
                    shutil.rmtree(store)
        self.save()

    def save(self) -> None:
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=2) + "\n")
        os.replace(tmp, self.path)

    def on_case(self, case) -> None:
        key = _case_key(case.entry, case.level, case.without)
        if key in self.data["cases"]:
            self.segment["reopened_s"] += case.wall_s
        else:
            self.data["cases"][key] = {"wall_s": case.wall_s, "segment": len(self.data["segments"]) - 1}
            self.segment["cases_flown"] += 1
        self.segment["counted_s"] = time.perf_counter() - self.t0 - self.segment["reopened_s"]
        self.save()

    def finish(self) -> None:
        self.segment["counted_s"] = time.perf_counter() - self.t0 - self.segment["reopened_s"]
        self.segment["complete"] = True
        self.save()


def evaluate_suite(
    suite: str = "reentry-v1",
    controllers=SUITE_CONTROLLERS,
    runs: int = 100,
    ablation: bool = True,
    entries=None,
    duration_s: float | None = None,
    out: str | None = None,
    workers: int = 0,
    resume: bool = False,
) -> dict:
    """``rlvsim evaluate`` of a whole suite (``entries``: a subset of its entries;
    ``duration_s``: every entry shortened to this, for quick and smoke runs) in this process,
    into a fresh folder (or ``out``, to keep and resume). Reports the wall time, the runs
    flown (ablations included) and their simulated seconds, runs per minute, and the wall
    time of each case (compilation included: each case compiles one kernel per controller,
    or loads it from the persistent cache). ``workers``: 0 in this process, else a local
    Dask cluster of that many processes for every case. ``resume`` (with ``out``): keep
    each case's wall time in ``out``'s ledger (``_Ledger``), so that a measurement cut off
    goes on from where it stopped and reports the whole suite's time."""
    from rlvsim.campaign.evaluate import evaluate
    from rlvsim.campaign.suite import Suite, SuiteFile
    from rlvsim.config import load_toml, resolve_shipped, validate

    if resume and out is None:
        raise ValueError("resume needs out: the folder whose ledger is resumed")
    path = resolve_shipped(suite, ("suites",), "suite")
    data = load_toml(path)
    if entries is not None:
        data["entry"] = [e for e in data["entry"] if e["name"] in entries]
        if "ablation_entries" in data["suite"]:
            data["suite"]["ablation_entries"] = [n for n in data["suite"]["ablation_entries"] if n in entries]
    if duration_s is not None:
        data["suite"].pop("history_interval", None)  # the envelopes' histories: not what is timed here
        for e in data["entry"]:
            e["duration"] = {"value": float(duration_s), "unit": "s"}
            e["metrics_start"] = {"value": 0.0, "unit": "s"}
    s = Suite(validate(SuiteFile, data, str(path)), data, path.parent.resolve(), str(path), runs=runs)
    root = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="rlvsim-evaluate-"))
    ledger = None
    if resume:
        root.mkdir(parents=True, exist_ok=True)
        ledger = _Ledger(
            root,
            {
                "suite": suite,
                "controllers": list(controllers),
                "runs": runs,
                "ablation": ablation,
                "entries": None if entries is None else list(entries),
                "duration_s": duration_s,
                "workers": workers,
            },
        )
    try:
        t0 = time.perf_counter()
        ev = evaluate(
            s,
            list(controllers),
            root,
            progress=False,
            ablation=ablation,
            workers=workers,
            on_case=None if ledger is None else ledger.on_case,
        )
        wall = time.perf_counter() - t0
        if ledger is not None:
            ledger.finish()
    finally:
        if out is None:
            shutil.rmtree(root, ignore_errors=True)
    case_wall = {_case_key(c.entry, c.level, c.without): c.wall_s for c in ev.cases}
    extra = {}
    if ledger is not None:
        segs = ledger.data["segments"]
        wall = sum(g["counted_s"] for g in segs)
        case_wall = {k: v["wall_s"] for k, v in ledger.data["cases"].items()}
        extra = {
            "segments": len(segs),
            "ledger": str(ledger.path),
            "commits": sorted({g["commit"] or "?" for g in segs}),
            "cpu_models": sorted({g["cpu_model"] or "?" for g in segs}),
        }
    flown = 0
    sim_s = 0.0
    for c in ev.cases:
        entry = next(e for e in s.spec.entry if e.name == c.entry)
        camp = s.campaign(
            entry,
            c.level,
            list(controllers),
            realism=None if c.without is None else {**s.levels[c.level], "off": [c.without]},
        )
        n = camp.runs * len(controllers)
        flown += n
        sim_s += n * camp.scenario.spec.simulation.duration
    return {
        "suite": suite,
        "controllers": list(controllers),
        "runs_per_entry": runs,
        "ablation": ablation,
        "cases": len(ev.cases),
        "runs_flown": flown,
        "simulated_s": sim_s,
        "wall_s": wall,
        "runs_per_min": 60.0 * flown / wall,
        "simulated_s_per_wall_s": sim_s / wall,
        "case_wall_s": case_wall,
        "workers": workers,
        **extra,
        "note": f"{'one process' if not workers else f'{workers} local Dask workers'}; every case compiles "
        "(or loads from the persistent cache) one kernel "
        "per controller; runs of every length counted alike in runs_per_min"
        + (f"; measured in {len(ledger.data['segments'])} resumed segment(s) (ledger)" if ledger else ""),
    }

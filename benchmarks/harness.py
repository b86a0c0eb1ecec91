"""Benchmark harness: runs each workload in its own process, prints a table, writes JSON.

``main(json_path, quick)`` is what ``rlvsim bench [--json FILE] [--quick]`` and
``python -m benchmarks`` call. Each workload of ``WORKLOADS`` runs in a fresh
``python -m benchmarks.harness --worker NAME`` process, so that its peak resident
memory (``getrusage(RUSAGE_SELF).ru_maxrss``) is its own and nothing compiled by one
workload speeds up another. The parent gathers the workers' JSON, adds the ratios of
the peers to rlvsim (``ratio_to_rlvsim``: the peer's throughput divided by rlvsim's on
the same work, so 0.05 means the peer is 20 times slower) and the machine's
description, prints a ``rich`` table and writes the JSON file.

docs/benchmarks.md describes the workloads and the peers.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from benchmarks.common import REPO_ROOT, write_report

SCHEMA = "rlvsim-bench/1"
_RESULT_MARK = "@@RLVSIM-BENCH-RESULT@@"


@dataclass(frozen=True)
class Workload:
    """A named workload: a function of ``benchmarks.workloads`` and its arguments (full,
    quick and smoke). ``smoke``: the smallest arguments that still run every part of the
    workload (tests/test_benchmarks.py checks the harness with them; not numbers to quote,
    not even the quick ones)."""

    name: str
    description: str
    function: str
    full: dict = field(default_factory=dict)
    quick: dict = field(default_factory=dict)
    smoke: dict = field(default_factory=dict)
    timeout_s: float = 1800.0
    requires: tuple[str, ...] = ()  # modules the workload needs; without them it is skipped


WORKLOADS: tuple[Workload, ...] = (
    Workload(
        "plant_single",
        "paper RLV plant (case 1), RK4 at 1 ms in a jitted lax.scan, one run",
        "plant_steps",
        {"n_steps": 5000, "repeats": 5},
        {"n_steps": 500, "repeats": 2},
        {"n_steps": 50, "repeats": 1},
    ),
    Workload(
        "plant_batched",
        "the same plant under jax.vmap over initial states, cost per run-step",
        "plant_steps",
        {"n_steps": 1000, "batch": 1024, "repeats": 3},
        {"n_steps": 100, "batch": 64, "repeats": 1},
        {"n_steps": 20, "batch": 4, "repeats": 1},
    ),
    Workload(
        "closed_loop_warm",
        "case 1, CAFHC at 1 kHz, 5 fuzzy sets per input: one 25-s run, compiled",
        "closed_loop_warm",
        {"duration_s": None, "repeats": 2},
        {"duration_s": 1.0, "repeats": 1},
        {"duration_s": 0.05, "repeats": 1},
    ),
    Workload(
        "baselines",
        "case 1, CAFHC and the baseline controllers (NDI, SMC, backstepping, PID, LQR) side by side: "
        "warm 25-s runs and their ratio to CAFHC",
        "baselines_warm",
        {"duration_s": None, "repeats": 5},
        {"duration_s": 1.0, "repeats": 1, "controllers": ("ndi",)},
        {"duration_s": 0.05, "repeats": 1, "controllers": ("ndi",)},
    ),
    Workload(
        "compile",
        "first runs: prepare, trace and lower, XLA compile, compiled run, for case 2 (CAFHC, PID), "
        "the winged-cone descent (PID) and case 2 at reentry-v1's flight level (CAFHC)",
        "compile_time",
        {"duration_s": 5.0, "repeats": 5},
        {"duration_s": 0.5, "repeats": 1, "cases": (("case2", "pid", None),)},
        {"duration_s": 0.02, "repeats": 1, "cases": (("case2", "pid", None),)},
    ),
    Workload(
        "gradient",
        "the gradient of whole case-2 PID runs of 1, 5 and 25 s, in reverse mode (checkpointed; 1 s also "
        "without) and forward mode, and of a 1-s CAFHC run in reverse mode: compile and run times against "
        "the forward loop, memory",
        "gradient_horizon",
        {"horizons": (1.0, 5.0, 25.0), "plain_up_to_s": 1.0, "reverse_only": (("cafhc", (1.0,)),)},
        {"horizons": (0.2, 1.0), "plain_up_to_s": 0.2, "reverse_only": ()},
        {"horizons": (0.05,), "plain_up_to_s": 0.05, "reverse_only": ()},
    ),
    Workload(
        "closed_loop_cold",
        "`rlvsim run case1` in a fresh process, empty then warm compilation cache",
        "closed_loop_cold",
        {"duration_s": None},
        {"duration_s": 0.1},
        {"duration_s": 0.02},
    ),
    Workload(
        "campaign",
        "case 2, CAFHC: batched runs per minute (jit(vmap(run_loop)))",
        "campaign_throughput",
        {"batch_sizes": [1, 4, 16, 64, 256, 1024, 4096], "duration_s": 0.2, "repeats": 2},
        {"batch_sizes": [1, 8, 64], "duration_s": 0.02, "repeats": 1},
        {"batch_sizes": [1, 4], "duration_s": 0.02, "repeats": 1},
        timeout_s=3600.0,
    ),
    Workload(
        "float32",
        "float32 against float64: case-2 campaign batches (CAFHC, PID) in both, runs/min and their ratio; "
        "accuracy of the paper cases' metrics and of the NESC check cases",
        "float32_against_float64",
        {"batch": 64, "duration_s": 0.2, "repeats": 2},
        {"batch": 16, "duration_s": 0.05, "repeats": 1, "nesc_cases": 2, "paper_duration_s": 3.0},
        {
            "batch": 2,
            "duration_s": 0.02,
            "repeats": 1,
            "nesc_cases": 1,
            "paper_duration_s": 0.5,
            "controllers": ("pid",),
        },
    ),
    Workload(
        "campaign_alongside",
        "case 2, CAFHC and PID: batched runs per minute per core against an older version installed "
        "alongside (--alongside DIR), side by side; this version also in float32",
        "campaign_alongside",
        {"batch_sizes": (16, 32, 64, 128, 256, 1024), "duration_s": 0.2, "repeats": 2, "rounds": 2},
        {"batch_sizes": (64,), "duration_s": 0.05, "repeats": 1, "rounds": 1},
        {"batch_sizes": (2,), "duration_s": 0.02, "repeats": 1, "rounds": 1, "controllers": ("pid",)},
        timeout_s=7200.0,
    ),
    Workload(
        "campaign_both_cores",
        "case 2 dispersed campaign on 2 local Dask workers (rlvsim campaign), metrics only",
        "campaign_both_cores",
        {"runs": 512, "duration_s": 5.0, "workers": 2, "chunk_size": 64},
        {"runs": 16, "duration_s": 0.2, "workers": 2, "chunk_size": 8},
        # smoke: one worker (each worker compiles the kernel; the Dask path is the same)
        {"runs": 4, "duration_s": 0.02, "workers": 1, "chunk_size": 2},
        timeout_s=3600.0,
        requires=("psutil",),
    ),
    Workload(
        "evaluate_suite",
        "rlvsim evaluate: the whole reentry-v1 suite, 8 controllers, 100 runs per entry, "
        "ablations included, on a local Dask cluster of 2 workers (one per core of the reference machine)",
        "evaluate_suite",
        {"runs": 100, "workers": 2},
        {"runs": 2, "controllers": ("pid", "cafhc"), "entries": ("case2", "hl20_glide"), "duration_s": 2.0},
        {"runs": 2, "controllers": ("pid",), "entries": ("case2",), "duration_s": 0.05, "ablation": False},
        timeout_s=86400.0,
    ),
    Workload(
        "peer_jsbsim",
        "JSBSim flying the same rigid body and aerodynamics, plant only",
        "jsbsim_peer",
        {"n_steps": 20000, "batch": 256, "batch_steps": 1000, "repeats": 3},
        {"n_steps": 2000, "batch": 16, "batch_steps": 100, "repeats": 1},
        {"n_steps": 200, "batch": 4, "batch_steps": 20, "repeats": 1},
        requires=("jsbsim",),
    ),
    Workload(
        "peer_numpy_loop",
        "NumPy, Python loop per step: case 1 CAFHC closed loop",
        "python_peer",
        {"peer": "numpy_loop", "duration_s": 2.0},
        {"peer": "numpy_loop", "duration_s": 0.1},
        {"peer": "numpy_loop", "duration_s": 0.02},
    ),
    Workload(
        "peer_scipy_ivp",
        "scipy.integrate.solve_ivp between controller samples: case 1 CAFHC",
        "python_peer",
        {"peer": "scipy_ivp", "duration_s": 1.0},
        {"peer": "scipy_ivp", "duration_s": 0.05},
        {"peer": "scipy_ivp", "duration_s": 0.02},
    ),
)
WORKLOAD_NAMES = tuple(w.name for w in WORKLOADS)
#: the workloads that ``--resume DIR`` keeps in DIR and continues after a cut-off (hours long)
RESUMABLE = ("evaluate_suite",)


def arguments(w: Workload, quick: bool = False, smoke: bool = False) -> dict:
    """The arguments ``w`` runs with: smoke, else quick, else full."""
    return dict(w.smoke if smoke else w.quick if quick else w.full)


# ----------------------------------------------------------------------------- machine description
def _read(path: str) -> str:
    try:
        return Path(path).read_text()
    except OSError:
        return ""


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git_dirs() -> tuple[Path, Path]:
    """The checkout's git folder and the repository's common one: ``.git`` itself, or, in a
    linked worktree, where its ``.git`` file points (``gitdir: ...``) and that folder's
    ``commondir`` (where the branches and packed refs are)."""
    dot = REPO_ROOT / ".git"
    text = _read(str(dot)) if dot.is_file() else ""
    if not text.startswith("gitdir: "):
        return dot, dot
    git_dir = (REPO_ROOT / text[len("gitdir: ") :].strip()).resolve()
    common = _read(str(git_dir / "commondir")).strip()
    return git_dir, (git_dir / common).resolve() if common else git_dir


def _git_commit() -> str | None:
    """The checked-out commit, read from .git (no git command is run); a linked worktree too."""
    git_dir, common = _git_dirs()
    head = _read(str(git_dir / "HEAD")).strip()
    if head.startswith("ref: "):
        ref = head[5:]
        value = _read(str(git_dir / ref)).strip() or _read(str(common / ref)).strip()
        if not value:
            for line in _read(str(common / "packed-refs")).splitlines():
                if line.endswith(" " + ref):
                    value = line.split()[0]
        return value or None
    return head or None


def machine_info() -> dict:
    """CPU model, core counts, memory, OS, Python and the versions that matter."""
    cpu = next(
        (
            line.split(":", 1)[1].strip()
            for line in _read("/proc/cpuinfo").splitlines()
            if line.startswith("model name")
        ),
        platform.processor() or None,
    )
    mem_kib = next(
        (int(line.split()[1]) for line in _read("/proc/meminfo").splitlines() if line.startswith("MemTotal:")), None
    )
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count()
    return {
        "cpu_model": cpu,
        "logical_cores": os.cpu_count(),
        "usable_cores": usable,
        "memory_gib": None if mem_kib is None else round(mem_kib / 2**20, 2),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {name: _version(name) for name in ("rlvsim", "jax", "jaxlib", "numpy", "scipy", "jsbsim")},
        "git_commit": _git_commit(),
        "date_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "env": {
            k: os.environ[k]
            for k in ("XLA_FLAGS", "JAX_PLATFORMS", "OPENBLAS_CORETYPE", "OMP_NUM_THREADS")
            if k in os.environ
        },
    }


# ----------------------------------------------------------------------------- worker side
def _peak_rss_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # ru_maxrss is KiB on Linux


def _worker(name: str, quick: bool, smoke: bool = False, resume: str | None = None) -> int:
    """Run one workload in this process and print its record (one marked JSON line).
    ``resume``: a folder that a resumable workload keeps its state in and goes on from."""
    w = {x.name: x for x in WORKLOADS}[name]
    import rlvsim  # noqa: F401  (float64) -- imports JAX: the baseline memory of every worker
    from benchmarks import workloads

    rss_import = _peak_rss_mib()
    fn: Callable[..., dict] = getattr(workloads, w.function)
    kwargs = arguments(w, quick, smoke)
    if resume is not None:
        if w.name not in RESUMABLE:
            raise SystemExit(f"--resume: {w.name} does not resume; resumable: {', '.join(RESUMABLE)}")
        kwargs.update(out=resume, resume=True)
    t0 = time.perf_counter()
    results = fn(**kwargs)
    record = {
        "name": w.name,
        "description": w.description,
        "function": w.function,
        "arguments": kwargs,
        "results": results,
        "workload_wall_s": time.perf_counter() - t0,
        "rss_after_import_mib": rss_import,
        "peak_rss_mib": _peak_rss_mib(),
    }
    print(_RESULT_MARK + json.dumps(record), flush=True)
    return 0


# ----------------------------------------------------------------------------- parent side
def run_workload(w: Workload, quick: bool, smoke: bool = False, resume: str | None = None) -> dict:
    """Run ``w`` in a fresh process; returns its record (or one with an ``error`` or ``skipped``)."""
    import importlib.util

    missing = [m for m in w.requires if importlib.util.find_spec(m) is None]
    if missing:
        return {
            "name": w.name,
            "description": w.description,
            "skipped": f"{', '.join(missing)} not installed (pip install {' '.join(missing)})",
        }
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    cmd = (
        [sys.executable, "-m", "benchmarks.harness", "--worker", w.name]
        + (["--quick"] if quick else [])
        + (["--smoke"] if smoke else [])
        + (["--resume", str(Path(resume).resolve())] if resume else [])
    )
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=w.timeout_s)
    except subprocess.TimeoutExpired:
        return {"name": w.name, "description": w.description, "error": f"timed out after {w.timeout_s:g} s"}
    wall = time.perf_counter() - t0
    for line in proc.stdout.splitlines():
        if line.startswith(_RESULT_MARK):
            record = json.loads(line[len(_RESULT_MARK) :])
            record["process_wall_s"] = wall
            return record
    tail = (proc.stderr or proc.stdout)[-3000:]
    return {"name": w.name, "description": w.description, "error": f"exit status {proc.returncode}: {tail}"}


def add_ratios(records: list[dict]) -> None:
    """``ratio_to_rlvsim`` for the Python peers, against the warm closed-loop run."""
    by = {r["name"]: r for r in records}
    warm = by.get("closed_loop_warm", {}).get("results")
    for name in ("peer_numpy_loop", "peer_scipy_ivp"):
        peer = by.get(name, {}).get("results")
        if peer and warm:
            peer["rlvsim_samples_per_s"] = warm["samples_per_s"]
            peer["ratio_to_rlvsim"] = peer["samples_per_s"] / warm["samples_per_s"]


# ----------------------------------------------------------------------------- against a recorded baseline
#: where ``--record-baseline`` writes the report and ``--baseline`` reads it by default
BASELINE_REPORT = REPO_ROOT / "benchmarks" / "results" / "baseline.json"
#: the fields that tell the rows of a list of results apart (a batch, a horizon, a case)
_ROW_KEYS = (
    "name",
    "scenario",
    "controller",
    "level",
    "precision",
    "batch",
    "horizon_s",
    "mode",
    "checkpoint",
    "entry",
)
#: numbers with a time unit that are a workload's inputs, not its measures
_INPUTS = {"duration_s", "step_s", "scaled_to_s", "horizon_s", "plain_up_to_s", "timeout_s", "paper_duration_s"}


def _is_measure(key: str) -> bool:
    if key in _INPUTS:
        return False
    return (
        key.endswith(("_s", "_per_s", "_mib", "_per_min", "_per_min_25s", "_per_wall_s", "ratio", "speedup"))
        or "_to_" in key
        or key == "us_per_run_step"
    )


def _flatten(prefix: str, obj, out: dict[str, float], context: dict | None = None) -> None:
    """``context``: the identifying fields of the dicts around ``obj``; a row that lacks
    one of them takes it from there (an older report's gradient rows name no controller:
    the workload's)."""
    context = dict(context or {})
    if isinstance(obj, dict):
        context.update({k: obj[k] for k in _ROW_KEYS if k in obj and not isinstance(obj[k], (dict, list))})
        for k, v in obj.items():
            if isinstance(v, (dict, list)):
                _flatten(f"{prefix}.{k}" if prefix else k, v, out, context)
            elif isinstance(v, (int, float)) and not isinstance(v, bool) and _is_measure(k):
                out[f"{prefix}.{k}" if prefix else k] = float(v)
    elif isinstance(obj, list):
        for i, item in enumerate(obj):
            ident = str(i)
            if isinstance(item, dict):
                keys = {**context, **item}
                ident = ",".join(f"{k}={keys[k]}" for k in _ROW_KEYS if k in keys) or ident
            _flatten(f"{prefix}[{ident}]", item, out, context)


def measures(record: dict) -> dict[str, float]:
    """A record's measured numbers (times, rates, memory, ratios), flattened to paths such
    as ``batches[batch=64].runs_per_min_25s``; a list's rows are named by their
    identifying fields (``_ROW_KEYS``), so that two reports' rows pair up."""
    out: dict[str, float] = {}
    if isinstance(record.get("results"), dict):
        _flatten("", record["results"], out)
    for k in ("workload_wall_s", "peak_rss_mib"):
        if isinstance(record.get(k), (int, float)):
            out[k] = float(record[k])
    return out


def against_baseline(report: dict, baseline: dict, source: str) -> dict:
    """Every measure of ``report`` that ``baseline`` (an earlier report) also has, with the
    ratio now / then; the baseline's commit, date and machine, and whether the machine is
    the same CPU model (ratios across machine classes say little)."""
    then = {r["name"]: measures(r) for r in baseline.get("workloads", []) if "results" in r}
    rows = []
    for rec in report["workloads"]:
        old = then.get(rec["name"])
        if not old or "results" not in rec:
            continue
        for path, value in measures(rec).items():
            if path in old and old[path] != 0.0:
                rows.append(
                    {
                        "workload": rec["name"],
                        "measure": path,
                        "baseline": old[path],
                        "now": value,
                        "ratio": value / old[path],
                    }
                )
    m = baseline.get("machine", {})
    return {
        "file": source,
        "commit": m.get("git_commit"),
        "date_utc": m.get("date_utc"),
        "cpu_model": m.get("cpu_model"),
        "same_cpu_model": m.get("cpu_model") == report["machine"].get("cpu_model"),
        "quick": baseline.get("quick"),
        "smoke": baseline.get("smoke"),
        "rows": rows,
    }


def print_against_baseline(against: dict, console) -> None:
    from rich.table import Table

    commit = (against.get("commit") or "?")[:9]
    title = f"against the baseline report {against['file']} ({commit}, {against.get('date_utc')})"
    table = Table(title=title, title_justify="left")
    for col, just in (
        ("workload", "left"),
        ("measure", "left"),
        ("baseline", "right"),
        ("now", "right"),
        ("now / baseline", "right"),
    ):
        table.add_column(col, justify=just)
    last = None
    for row in against["rows"]:
        if last is not None and row["workload"] != last:
            table.add_section()
        table.add_row(
            row["workload"] if row["workload"] != last else "",
            row["measure"],
            _fmt(row["baseline"]),
            _fmt(row["now"]),
            f"{row['ratio']:.3g}",
        )
        last = row["workload"]
    console.print(table)
    if not against["rows"]:
        console.print("the baseline report has none of these measures")
    console.print(
        "now / baseline: for times (_s) and memory (_mib) below 1 is better; for rates (_per_s, _per_min) above 1."
        + (
            ""
            if against["same_cpu_model"]
            else f" [yellow]The baseline was measured on another CPU "
            f"({against.get('cpu_model')}): the ratios compare machines as much as versions.[/]"
        )
    )


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        s = f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3g}"
        return f"{s} {unit}".strip()
    return str(x)


def summary_rows(record: dict) -> list[tuple[str, str, str]]:
    """(measure, value, ratio to rlvsim) lines of a record for the table."""
    r = record.get("results")
    if r is None:
        if "skipped" in record:
            return [("skipped", record["skipped"], "")]
        return [("error", record.get("error", "?")[:200], "")]
    name = record["name"]
    ratio = _fmt(r.get("ratio_to_rlvsim")) if "ratio_to_rlvsim" in r else ""
    if name == "plant_single":
        return [
            ("RK4 steps per second", _fmt(r["steps_per_s"], "/s"), ""),
            ("first call (compile + run)", _fmt(r["first_call_s"], "s"), ""),
        ]
    if name == "plant_batched":
        return [
            (f"run-steps per second, batch {r['batch']}", _fmt(r["run_steps_per_s"], "/s"), ""),
            ("cost per run-step", _fmt(r["us_per_run_step"], "us"), ""),
        ]
    if name == "closed_loop_warm":
        return [
            (f"{r['duration_s']:g}-s run, compiled", _fmt(r["wall_s"], "s"), ""),
            ("samples per second", _fmt(r["samples_per_s"], "/s"), ""),
            ("first call (compile + run)", _fmt(r["first_call_s"], "s"), ""),
        ]
    if name == "baselines":
        return [
            (
                f"{c}: {r['duration_s']:g}-s run, compiled (CPU {_fmt(v['cpu_s'], 's')}); ratio: to CAFHC",
                _fmt(v["wall_s"], "s"),
                _fmt(v["ratio_to_cafhc"]),
            )
            for c, v in r["controllers"].items()
        ]
    if name == "compile":
        return [
            (
                f"{c['scenario']} {c['controller']} at {c['level']}: XLA compile "
                f"(prepare {_fmt(c['prepare_s'], 's')}, lower {_fmt(c['lower_s'], 's')}, "
                f"run {_fmt(c['run_s'], 's')})",
                _fmt(c["compile_s"], "s"),
                "",
            )
            for c in r["cases"]
        ]
    if name == "gradient":
        return [
            (
                f"{row.get('controller', r['controller'])}, {row['horizon_s']:g} s, {row['mode']} mode"
                f"{', checkpointed' if row['checkpoint'] else ''}: gradient memory "
                f"(forward {_fmt(row['forward_memory_mib'], 'MiB')}); compile {_fmt(row['gradient_compile_s'], 's')}, "
                f"{_fmt(row['compile_ratio'])} x the cost's forward"
                + (
                    f", {_fmt(row['compile_ratio_to_run'])} x the forward loop's"
                    if "compile_ratio_to_run" in row
                    else ""
                )
                + f"; run {_fmt(row['gradient_run_s'], 's')}, "
                f"{_fmt(row['run_ratio'])} x forward",
                _fmt(row["gradient_memory_mib"], "MiB"),
                "",
            )
            for row in r["rows"]
        ]
    if name == "closed_loop_cold":
        return [
            (f"`rlvsim run`, {r['duration_s']:g} s, empty cache", _fmt(r["empty_cache_wall_s"], "s"), ""),
            (
                "the same, warm cache; ratio: to the warm call",
                _fmt(r["warm_cache_wall_s"], "s"),
                _fmt(r.get("command_warm_cache_to_warm_call")),
            ),
        ] + (
            [
                (
                    f"first `rlvsim.simulate` in a new process, warm cache (import rlvsim "
                    f"{_fmt(r['import_rlvsim_s'], 's')} before it); ratio: to the warm call",
                    _fmt(r["first_call_s"], "s"),
                    _fmt(r["first_to_warm"]),
                ),
                ("warm `rlvsim.simulate` call", _fmt(r["warm_call_s"], "s"), ""),
                (
                    "the first call's time: trace / lower / compile or cache load (of it the load) / the warm "
                    "call's work / the rest (Python: imports on first use, set-up, result)",
                    " / ".join(
                        _fmt(r["first_call_phases_s"][k])
                        if k != "cache_load_s"
                        else f"({_fmt(r['first_call_phases_s'][k])})"
                        for k in ("trace_s", "lower_s", "compile_or_load_s", "cache_load_s", "warm_call_s", "rest_s")
                    )
                    + " s",
                    "",
                ),
            ]
            if "first_call_s" in r
            else []
        )
    if name == "campaign":
        return [(f"batch {b['batch']}: runs/min (25-s runs)", _fmt(b["runs_per_min_25s"]), "") for b in r["batches"]]
    if name == "float32":
        rows = [
            (
                f"{c['controller']}, batch {c['batch']}: runs/min (25-s runs) in float32; ratio: to float64's "
                f"{_fmt(c['float64_runs_per_min_25s'])}",
                _fmt(c["float32_runs_per_min_25s"]),
                _fmt(c["float32_to_float64"]),
            )
            for c in r["speed"]
        ]
        rows.append(
            (
                f"paper cases 1, 2 ({r['paper_duration_s']:g} s): largest relative difference of a metric",
                _fmt(r["paper_largest_relative_difference"]),
                "",
            )
        )
        for case, n in r["nesc"].items():
            a, b = n["float64"], n["float32"]
            rows.append(
                (
                    f"NESC {case}: variables within the NASA spread in float32 (float64: "
                    f"{a.get('within', a['status'])} of {a.get('compared', '?')}); altitude "
                    f"{_fmt(n.get('altitude_ft_difference'), 'ft')} from float64's",
                    str(b.get("within", b["status"])),
                    "",
                )
            )
        return rows
    if name == "campaign_alongside":
        if "skipped" in r:
            return [("skipped", r["skipped"], "")]
        commit = (r.get("alongside_commit") or "?")[:9]
        rows = []
        for c in r["controllers"]:
            rows.append(
                (
                    f"{c['controller']}: runs/min per core (25-s runs), batch {c['best_batch']}; ratio: to {commit}'s "
                    f"{_fmt(c['alongside_runs_per_min_25s'])} (batch {c['alongside_best_batch']})",
                    _fmt(c["runs_per_min_25s"]),
                    _fmt(c["ratio"]),
                )
            )
            if "float32_runs_per_min_25s" in c:
                rows.append(
                    (
                        f"{c['controller']} in float32, batch {c['float32_best_batch']}; ratio: to {commit}'s float64",
                        _fmt(c["float32_runs_per_min_25s"]),
                        _fmt(c["ratio_float32"]),
                    )
                )
        return rows
    if name == "campaign_both_cores":
        return [
            (f"runs/min (25-s runs), {r['workers']} workers", _fmt(r["runs_per_min_25s"]), ""),
            (f"{r['runs']} runs of {r['duration_s']:g} s: wall", _fmt(r["wall_s"], "s"), ""),
            ("driver + workers peak memory", _fmt(r["tree_peak_rss_mib"], "MiB"), ""),
            ("store size (metrics only)", _fmt(r["store_mib"], "MiB"), ""),
        ]
    if name == "evaluate_suite":
        return [
            (
                f"{r['suite']}: {len(r['controllers'])} controllers, {r['runs_per_entry']} runs per entry, "
                f"{r['cases']} cases, {r.get('workers', 0)} workers: wall",
                _fmt(r["wall_s"], "s"),
                "",
            ),
            ("runs flown (ablations included), runs/min", _fmt(r["runs_per_min"]), ""),
            ("simulated seconds per wall second", _fmt(r["simulated_s_per_wall_s"]), ""),
        ] + (
            [(f"measured in {r['segments']} resumed segment(s), commit(s) {', '.join(r['commits'])}", "", "")]
            if r.get("segments")
            else []
        )
    if name == "peer_jsbsim":
        return [
            ("JSBSim steps per second", _fmt(r["steps_per_s"], "/s"), ratio),
            ("rlvsim, same scenario, one run", _fmt(r["rlvsim_steps_per_s"], "/s"), ""),
            (
                f"rlvsim, batch {r['rlvsim_batch']}, run-steps/s",
                _fmt(r["rlvsim_batched_run_steps_per_s"], "/s"),
                _fmt(r["ratio_to_rlvsim_batched"]),
            ),
        ]
    if name in ("peer_numpy_loop", "peer_scipy_ivp"):
        return [
            ("samples per second", _fmt(r["samples_per_s"], "/s"), ratio),
            (f"25-s run (from {r['duration_s']:g} s)", _fmt(r["wall_25s_s"], "s"), ""),
        ]
    return [(k, _fmt(v), "") for k, v in r.items() if isinstance(v, (int, float))]


def print_table(report: dict, console=None) -> None:
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    m = report["machine"]
    v = m["versions"]
    mode = " (smoke)" if report.get("smoke") else " (quick)" if report["quick"] else ""
    title = f"rlvsim benchmarks{mode}: {m['cpu_model']}, {m['usable_cores']} cores, jax {v['jax']}"
    table = Table(title=title, title_justify="left")
    for col, just in (
        ("workload", "left"),
        ("measure", "left"),
        ("value", "right"),
        ("ratio", "right"),
        ("peak RSS", "right"),
    ):
        table.add_column(col, justify=just)
    for rec in report["workloads"]:
        rows = summary_rows(rec)
        peak = _fmt(rec.get("peak_rss_mib"), "MiB") if "peak_rss_mib" in rec else ""
        if rec["name"] == "closed_loop_cold" and rec.get("results"):
            peak = _fmt(rec["results"]["child_peak_rss_mib"], "MiB") + " (child)"
        for i, (measure, value, ratio) in enumerate(rows):
            table.add_row(rec["name"] if i == 0 else "", measure, value, ratio, peak if i == 0 else "")
        table.add_section()
    console.print(table)
    console.print(
        "ratio: a peer's throughput over rlvsim's on the same work (< 1: the peer is slower), or where the measure "
        "says so, to CAFHC or to the older version alongside. "
        "Short runs are timed and scaled to 25 s where the table says so."
    )


def machine_line(report: dict) -> str:
    """One line that says where and when ``report`` was measured (for docs/benchmarks.md)."""
    m = report["machine"]
    v = m["versions"]
    mode = " (smoke)" if report.get("smoke") else " (quick)" if report.get("quick") else ""
    return (
        f"Measured{mode} on {m['cpu_model']}, {m['usable_cores']} cores, {m['memory_gib']} GiB, "
        f"Python {m['python']}, jax {v['jax']}, commit {(m.get('git_commit') or '?')[:9]}, {m['date_utc']}."
    )


def markdown_table(report: dict) -> str:
    """The table of ``print_table`` as Markdown (for docs/benchmarks.md)."""
    lines = ["| workload | measure | value | ratio | peak RSS |", "|---|---|---:|---:|---:|"]
    for rec in report["workloads"]:
        peak = _fmt(rec.get("peak_rss_mib"), "MiB") if "peak_rss_mib" in rec else ""
        if rec["name"] == "closed_loop_cold" and rec.get("results"):
            peak = _fmt(rec["results"]["child_peak_rss_mib"], "MiB") + " (child)"
        for i, (measure, value, ratio) in enumerate(summary_rows(rec)):
            name, first_peak = (rec["name"], peak) if i == 0 else ("", "")
            lines.append(f"| {name} | {measure} | {value} | {ratio} | {first_peak} |")
    return "\n".join(lines) + "\n"


def main(
    json_path: str | None = None,
    quick: bool = False,
    only: Sequence[str] | None = None,
    console=None,
    smoke: bool = False,
    resume: str | None = None,
    alongside: str | None = None,
    baseline: str | None = None,
    record_baseline: bool = False,
) -> dict:
    """Run the benchmarks (``only``: a subset of ``WORKLOAD_NAMES``), print the table,
    write ``json_path`` if given; returns the report. ``smoke``: every workload at its
    smallest (``Workload.smoke``), to check that the harness works, not to measure.
    ``resume``: a folder that the one workload of ``only`` (one of ``RESUMABLE``) keeps
    its progress in, and goes on from when run again. ``alongside``: a checkout of an
    older version (with its ``.venv``) that ``campaign_alongside`` flies side by side.
    ``baseline``: an earlier report (default ``BASELINE_REPORT`` if it exists) whose every
    shared measure is printed as a ratio; ``record_baseline``: write this report there."""
    selected = [w for w in WORKLOADS if only is None or w.name in set(only)]
    unknown = set(only or ()) - set(WORKLOAD_NAMES)
    if unknown:
        raise ValueError(f"unknown workload(s) {', '.join(sorted(unknown))}; known: {', '.join(WORKLOAD_NAMES)}")
    if resume is not None and (len(selected) != 1 or selected[0].name not in RESUMABLE):
        raise ValueError(f"--resume needs --only with one of: {', '.join(RESUMABLE)}")
    baseline_path = Path(baseline) if baseline is not None else BASELINE_REPORT
    if baseline is not None and not baseline_path.is_file():
        raise ValueError(f"--baseline {baseline}: no such report")
    if alongside is not None:
        if not (Path(alongside) / "benchmarks" / "workloads.py").is_file():
            raise ValueError(f"--alongside {alongside}: not a checkout of rlvsim (no benchmarks/workloads.py)")
        os.environ["RLVSIM_BENCH_ALONGSIDE"] = str(Path(alongside).resolve())  # read by the worker
    from rich.console import Console

    console = console or Console()
    records = []
    for w in selected:
        with console.status(f"benchmark {w.name} ..."):
            records.append(run_workload(w, quick, smoke, resume))
    add_ratios(records)
    report = {
        "schema": SCHEMA,
        "quick": quick,
        "smoke": smoke,
        "machine": machine_info(),
        "definitions": {
            "ratio_to_rlvsim": "peer throughput / rlvsim throughput on the same work",
            "peak_rss_mib": "peak resident memory of the workload's own process (MiB)",
            "wall_25s_s": "wall time of one 25-s run; scaled from a shorter run where duration_s < 25",
        },
        "workloads": records,
    }
    print_table(report, console)
    if baseline_path.is_file() and not record_baseline:
        try:
            then = json.loads(baseline_path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"baseline report {baseline_path}: not a benchmark report ({e})") from None
        if then.get("schema") != SCHEMA:
            raise ValueError(f"baseline report {baseline_path}: schema {then.get('schema')!r}, expected {SCHEMA!r}")
        report["against_baseline"] = against_baseline(report, then, str(baseline_path))
        print_against_baseline(report["against_baseline"], console)
    if record_baseline:
        write_report(report, baseline_path)
        console.print(f"recorded {baseline_path} as the baseline of the next reports")
    if json_path is not None:
        write_report(report, json_path, console)
    return report


def cli(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON to FILE")
    parser.add_argument("--quick", action="store_true", help="smaller and shorter workloads (a smoke test)")
    parser.add_argument(
        "--smoke",
        action="store_true",
        help="every workload at its smallest: checks that the harness works (no numbers to quote)",
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", choices=WORKLOAD_NAMES, help="run only these workloads")
    parser.add_argument(
        "--resume",
        metavar="DIR",
        help="with --only evaluate_suite: keep its stores and each case's wall time in DIR, "
        "and go on from there when run again (a measurement of hours, cut off)",
    )
    parser.add_argument(
        "--alongside",
        metavar="DIR",
        help="a checkout of an older version, installed in DIR/.venv: campaign_alongside flies both side by side",
    )
    parser.add_argument(
        "--baseline",
        metavar="REPORT",
        help=f"print every measure as a ratio to this earlier report (default: {BASELINE_REPORT.relative_to(REPO_ROOT)}"
        " if it exists)",
    )
    parser.add_argument("--record-baseline", action="store_true", help="write this report as the baseline")
    parser.add_argument("--markdown", metavar="REPORT", help="print the table of an existing JSON report as Markdown")
    parser.add_argument("--worker", metavar="NAME", choices=WORKLOAD_NAMES, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.worker, args.quick, args.smoke, args.resume)
    if args.markdown:
        report = json.loads(Path(args.markdown).read_text())
        print(machine_line(report) + "\n\n" + markdown_table(report), end="")
        return 0
    try:
        report = main(
            args.json,
            args.quick,
            args.only,
            smoke=args.smoke,
            resume=args.resume,
            alongside=args.alongside,
            baseline=args.baseline,
            record_baseline=args.record_baseline,
        )
    except ValueError as e:
        parser.error(str(e))
    return 1 if any("error" in r for r in report["workloads"]) else 0


if __name__ == "__main__":
    sys.exit(cli())

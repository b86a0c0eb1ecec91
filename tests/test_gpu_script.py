"""The GPU benchmark script (``benchmarks/gpu.py``) runs, on a CPU, every path it takes on a GPU.

``python -m benchmarks.gpu --dry-run`` is run as CI runs it (a fresh process, batches of 2
and 8, runs of 10 ms): every program in both precisions reports a rate, its runs complete,
its memory and XLA's counts are there, and the batches it chose follow the rule from the
memory it measured. The rule itself, the budget's estimate and the expected figures are
checked as pure functions with made-up numbers; the ordering, the errors and the skipped
rows through ``measure`` with stand-in programs (tiny, compiled in a second).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from benchmarks import gpu  # noqa: E402

GIB = 2**30
MIB = 2**20


# ----------------------------------------------------------------------------- the rule, pure
def test_batch_rule_keeps_every_candidate_that_fits():
    # 80 GiB, 0.25 MiB per run: 1e5 runs are 24.4 GiB, within half the device
    choice = gpu.choose_batches((1_000, 10_000, 100_000), 0.25 * MIB, 100 * MIB, 80 * GIB)
    assert choice.batches == (1_000, 10_000, 100_000)
    assert choice.allowed_bytes == 40 * GIB


def test_batch_rule_replaces_a_candidate_that_does_not_fit_by_the_largest_that_does():
    # 80 GiB, 1 MiB per run, 100 MiB fixed: (40,960 - 100) runs fit in 40 GiB; 1e5 does not
    choice = gpu.choose_batches((1_000, 10_000, 100_000), 1 * MIB, 100 * MIB, 80 * GIB)
    assert choice.largest_fitting == 40_860
    assert choice.batches == (1_000, 10_000, 40_000)
    # 1 GiB: 412 runs fit in 512 MiB, none of the candidates
    assert gpu.choose_batches((1_000, 10_000, 100_000), 1 * MIB, 100 * MIB, 1 * GIB).batches == (400,)
    # a quarter of the device instead of half
    assert gpu.choose_batches((1_000, 10_000, 100_000), 1 * MIB, 0, 80 * GIB, fraction=0.25).batches == (
        1_000,
        10_000,
        20_000,
    )
    # nothing fits: nothing is run; memory unknown: every candidate is tried
    assert gpu.choose_batches((1_000,), 1 * MIB, 2 * GIB, 1 * GIB).batches == ()
    assert gpu.choose_batches((1_000, 10_000), 1 * MIB, 0, math.inf).batches == (1_000, 10_000)


def test_round_down_and_line():
    assert [gpu.round_down_1sig(n) for n in (0, 1, 9, 12, 40_960, 99_999, 100_000)] == [
        0,
        1,
        9,
        10,
        40_000,
        90_000,
        100_000,
    ]
    assert gpu.line_through(2, 10.0, 8, 22.0) == (2.0, 6.0)


def test_budget_estimate_extrapolates_the_probes():
    # compile 10 s; probes 0.1 s at 1e3 and 0.4 s at 1e4: 1e5 takes about 3.4 s per call
    est = gpu.estimate_row_s(10.0, [(1_000, 0.1), (10_000, 0.4)], 100_000, repeats=2)
    assert est == pytest.approx(10.0 + 3 * (0.1 + 0.3 / 9_000 * 99_000))
    assert gpu.estimate_row_s(5.0, [], 1_000, repeats=2) == 5.0  # nothing run yet: the compile alone
    assert gpu.estimate_row_s(5.0, [(10, 2.0), (20, 1.0)], 30, repeats=0) == 6.0  # not below the larger probe


def test_expected_bound_is_the_smaller_of_arithmetic_and_bandwidth():
    h100 = gpu.device_peaks("NVIDIA H100 80GB HBM3")
    assert h100.name == "H100 SXM" and gpu.device_peaks("NVIDIA H100 PCIe").name == "H100 PCIe"
    assert gpu.device_peaks("H200").name == "H200 SXM" and gpu.device_peaks("cpu") is None
    # 20,000 flops and 100 kB per run-sample: 3.35e12 / 1e5 = 3.35e7 samples/s (memory) < 1.7e9 (FP64)
    e = gpu.expected_bound(20_000.0, 100_000.0, 25_000.0, h100, "float64")
    assert e["bound_by"] == "memory bandwidth"
    assert e["bound_run_samples_per_s"] == pytest.approx(3.35e7)
    assert e["bound_runs_per_s_25s"] == pytest.approx(3.35e7 / 25_000)
    assert e["flops_bound_run_samples_per_s"] == pytest.approx(34e12 / 20_000)
    f = gpu.expected_bound(1e7, 100.0, 25_000.0, h100, "float32")  # arithmetic-bound, at the FP32 peak
    assert f["bound_by"] == "arithmetic" and f["bound_run_samples_per_s"] == pytest.approx(67e12 / 1e7)
    assert gpu.expected_bound(1.0, 1.0, 1.0, None, "float64")["bound_runs_per_s_25s"] is None


# ----------------------------------------------------------------------------- ordering, errors, budget
def _stand_in(monkeypatch, memory_limit_bytes: float):
    """``measure`` with tiny programs (8 kB per run) for every workload, ``cafhc`` failing."""
    import jax

    def program(self, g):
        if g.workload == "cafhc":
            raise RuntimeError("RESOURCE_EXHAUSTED: out of memory (stand-in)")
        return gpu.Program(
            workload=g.workload,
            precision=g.precision,
            description="stand-in",
            fn=jax.vmap(lambda x: 2.0 * x),
            inputs=lambda batch: (np.ones((batch, 1000), np.float32),),
            samples_per_run=10,
            sample_s=1e-3,
            completed=lambda out: int(out.shape[0]),
            stage_evaluations=4,
        )

    def evaluate_cost(self, g, batch):
        self.evaluate_cost[g.precision] = {"flops": 10.0, "transcendentals": 1.0, "bytes_accessed": 100.0}

    device = {**gpu.describe_device(), "memory_limit_bytes": memory_limit_bytes}
    monkeypatch.setattr(gpu._Run, "program", program)
    monkeypatch.setattr(gpu._Run, "_evaluate_cost", evaluate_cost)
    monkeypatch.setattr(gpu, "describe_device", lambda: device)


def test_measure_orders_probes_first_records_errors_and_follows_the_rule(monkeypatch):
    # 8,000 bytes per run; 200,000 bytes of device: 12 runs fit in half of it, so (2, 8, 10)
    _stand_in(monkeypatch, 200_000)
    settings = gpu.Settings(batches=(2, 8, 16), duration_s=0.01, plant_steps=10, repeats=1, dry_run=True)
    report = gpu.measure(settings, budget_s=600.0, expected="H100")
    rows = [(r["workload"], r["precision"], r["batch"], r["status"]) for r in report["rows"]]
    probes = [(w, p, b) for p in ("float64", "float32") for w in ("cafhc", "pid", "plant") for b in (2, 8)]
    assert [r[:3] for r in rows[: len(probes)]] == probes  # every program's probes before any larger batch
    larger = rows[len(probes) :]
    assert larger == [
        ("cafhc", "float64", None, "skipped"),
        ("pid", "float64", 10, "ok"),
        ("plant", "float64", 10, "ok"),
        ("cafhc", "float32", None, "skipped"),
        ("pid", "float32", 10, "ok"),
        ("plant", "float32", 10, "ok"),
    ]
    for r in report["rows"]:
        if r["workload"] == "cafhc" and r["batch"] is not None:
            assert r["status"] == "error" and "RESOURCE_EXHAUSTED" in r["error"]
        elif r["status"] == "ok":
            assert r["completed"] == r["batch"] and r["runs_per_s_25s"] > 0
            assert r["bound_runs_per_s_25s"] > 0 and r["fraction_of_bound"] > 0
    by = {(p["workload"], p["precision"]): p for p in report["programs"]}
    pid = by[("pid", "float64")]
    assert pid["memory_per_run_mib"] * MIB == pytest.approx(8_000, rel=0.01)
    assert pid["batches_chosen"] == [2, 8, 10]
    assert pid["stage_evaluations_added"] == 3  # the 3 RK4 stages XLA's loop counts leave out
    assert pid["flops_per_run_sample"] == pytest.approx(pid["loop_body_per_run"]["flops"] + 30.0)
    assert "batches_chosen" not in by[("cafhc", "float64")]
    table = gpu.markdown(report)
    assert "RESOURCE_EXHAUSTED" in table and "H100 SXM" in table


def test_a_spent_budget_skips_every_row_and_says_why(monkeypatch):
    _stand_in(monkeypatch, 200_000)
    report = gpu.measure(gpu.DRY_RUN, budget_s=0.0)
    assert report["rows"] and all(r["status"] == "skipped" for r in report["rows"])
    assert all("time budget" in r["reason"] for r in report["rows"] if r["batch"] is not None)
    assert all("probes" in r["reason"] for r in report["rows"] if r["batch"] is None)


# ----------------------------------------------------------------------------- the dry run, as CI runs it
@pytest.fixture(scope="module")
def dry_run(tmp_path_factory):
    """``python -m benchmarks.gpu --dry-run --json FILE`` in a fresh process: (report, stdout).
    XLA:CPU's backend optimisation is turned down in it: compiling is most of a dry run's
    time, and neither the programs' HLO (what XLA counts) nor any path of the script
    depends on it."""
    path = tmp_path_factory.mktemp("gpu") / "gpu.json"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    fast = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"
    env["XLA_FLAGS"] = " ".join(filter(None, [env.get("XLA_FLAGS"), fast]))
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks.gpu", "--dry-run", "--json", str(path)],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-3000:]
    return json.loads(path.read_text()), proc.stdout


def test_dry_run_measures_every_program_in_both_precisions(dry_run):
    report, stdout = dry_run
    assert report["schema"] == gpu.SCHEMA and report["dry_run"] is True
    assert report["machine"]["versions"]["jax"] and report["device"]["memory_limit_bytes"] > 0
    ok = [r for r in report["rows"] if r["status"] == "ok"]
    assert len(ok) == len(report["rows"]) == 2 * 3 * len(gpu.DRY_RUN.batches)  # nothing failed, nothing skipped
    assert {(r["workload"], r["precision"], r["batch"]) for r in ok} == {
        (w, p, b) for w, p in gpu.GROUPS for b in gpu.DRY_RUN.batches
    }
    seconds = {(p["workload"], p["precision"]): p["samples_per_run"] * p["sample_s"] for p in report["programs"]}
    for r in ok:
        for key in ("runs_per_s_25s", "run_samples_per_s", "compile_s", "wall_s", "xla_memory_mib"):
            assert math.isfinite(r[key]) and r[key] > 0, (key, r)
        assert r["completed"] == r["batch"], r
        assert r["device_peak_mib"] is None or r["device_peak_mib"] > 0
        flown_s = seconds[(r["workload"], r["precision"])]  # runs of 10 ms, scaled to 25 s
        assert flown_s == pytest.approx(0.01)
        assert r["runs_per_s_25s"] == pytest.approx(r["batch"] / r["wall_s"] * flown_s / 25.0)
    assert "cafhc" in stdout and "float32" in stdout and "expected: n/a" in stdout


def test_dry_run_counts_and_memory_per_program(dry_run):
    report, _ = dry_run
    assert len(report["programs"]) == len(gpu.GROUPS)
    for p in report["programs"]:
        assert p["probe_batches"] == list(gpu.DRY_RUN.batches)
        assert p["memory_per_run_mib"] > 0 and p["samples_per_25s_run"] == pytest.approx(25_000)
        assert p["stage_evaluations_added"] == 3 and p["evaluate_per_state"]["flops"] > 0
        for key in ("flops_per_run_sample", "transcendentals_per_run_sample", "bytes_per_run_sample"):
            assert p[key] > 0, (key, p["workload"], p["precision"])
    by = {(p["workload"], p["precision"]): p for p in report["programs"]}
    for prec in ("float64", "float32"):  # CAFHC's 1,500 adaptive parameters; PID's loop holds the plant
        cafhc, pid, plant = (by[(w, prec)]["flops_per_run_sample"] for w in ("cafhc", "pid", "plant"))
        assert cafhc > 2 * pid and pid > plant
        # float32 halves the memory traffic (within what XLA rearranges)
        ratio = by[("cafhc", "float32")]["bytes_per_run_sample"] / by[("cafhc", "float64")]["bytes_per_run_sample"]
        assert 0.35 < ratio < 0.7


def test_dry_run_chose_its_batches_by_the_rule(dry_run):
    report, _ = dry_run
    limit = report["device"]["memory_limit_bytes"]
    for p in report["programs"]:
        choice = gpu.choose_batches(
            gpu.DRY_RUN.batches, p["memory_per_run_mib"] * MIB, p["memory_fixed_mib"] * MIB, limit
        )
        assert p["batches_chosen"] == list(choice.batches) == list(gpu.DRY_RUN.batches)
        for b in p["batches_chosen"]:
            assert p["memory_fixed_mib"] + b * p["memory_per_run_mib"] <= p["memory_allowed_mib"]
        # the line through the probes is the memory XLA reports for them
        for b, probe in p["probes"].items():
            line = (p["memory_fixed_mib"] + int(b) * p["memory_per_run_mib"]) * MIB
            assert probe["memory_bytes"] == pytest.approx(line, rel=1e-9)


def test_markdown_of_the_report(dry_run, tmp_path, capsys):
    report, _ = dry_run
    path = tmp_path / "gpu.json"
    path.write_text(json.dumps(report))
    assert gpu.cli(["--markdown", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("| workload | precision | batch |")
    assert sum(line.startswith("| cafhc | float64 |") for line in lines) == 2 + 1  # two rows, one program
    assert "expected: n/a" in lines[-1]
    # the expected figures for a data-sheet device, from the report's own counts
    assert gpu.cli(["--markdown", str(path), "--expected", "H200"]) == 0
    out = capsys.readouterr().out
    assert "H200 SXM" in out and "memory bandwidth" in out
    h200 = gpu.with_expected(report, "H200")
    for p in h200["programs"]:
        flops_per_s = 34e12 if p["precision"] == "float64" else 67e12
        bound = min(4.8e12 / p["bytes_per_run_sample"], flops_per_s / p["flops_per_run_sample"])
        assert p["expected"]["bound_runs_per_s_25s"] == pytest.approx(bound / 25_000)


def test_rlvsim_bench_gpu_refuses_what_is_not_its_option():
    """``rlvsim bench --gpu`` is the script; its options are refused without it, an unknown
    device is refused naming the known ones, and the harness's options with it."""
    from typer.testing import CliRunner

    from rlvsim.cli import app

    runner = CliRunner()
    r = runner.invoke(app, ["bench", "--gpu", "--expected", "TPU9"])
    assert r.exit_code == 2 and "--expected 'TPU9': known devices: " in r.output and "H100" in r.output
    r = runner.invoke(app, ["bench", "--dry-run"])
    assert r.exit_code == 2 and "--dry-run and --expected are options of --gpu" in r.output
    r = runner.invoke(app, ["bench", "--gpu", "--only", "campaign"])
    assert r.exit_code == 2 and "are not options of it" in r.output

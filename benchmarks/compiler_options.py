"""One campaign program compiled twice, with XLA's default options and with others, side by side.

    python -m benchmarks.compiler_options --controller cafhc --batch 64 \\
        --option xla_cpu_use_fusion_emitters=false

The batched case-2 program of ``benchmarks.workloads.campaign_throughput`` (``jax.vmap``
of the closed loop over dispersed air densities and initial body rates) is traced and
lowered once, then compiled twice: with the default options, and with ``--option``'s
(``jax.stages.Lowered.compile(compiler_options)``, as ``XLA_FLAGS`` would set them for
the whole process). Both executables live in one process and are called in alternation
(each round swaps the order), so that the machine's drift falls on both alike: on the
2-core development machines the same program's time varies by 20-40 % between
processes, far more than most options change it. Reported: each compile time, the best
and the median time per run-step, their ratios, and how far the two attitude histories
differ (the largest difference over the batch, as a fraction of the largest attitude:
0 when they are bit-identical). The compile times are XLA's own only while JAX's persistent
compilation cache is off, as it is in a plain process (``JAX_COMPILATION_CACHE_DIR``
unset): a program found there is loaded, not compiled.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial

import numpy as np

from benchmarks.common import alternating, scenario_with, write_report


def parse_option(text: str) -> tuple[str, bool | int | float | str]:
    """``NAME=VALUE`` -> (name, value): ``true``/``false`` as booleans, then integers,
    then floats, else the text."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"--option: {text!r} is not NAME=VALUE (e.g. xla_cpu_use_fusion_emitters=false)")
    low = value.strip().lower()
    if low in ("true", "false"):
        return name.strip(), low == "true"
    for kind in (int, float):
        try:
            return name.strip(), kind(value)
        except ValueError:
            pass
    return name.strip(), value


def compare_options(
    options: dict,
    controller: str = "cafhc",
    batch: int = 64,
    duration_s: float = 0.2,
    rounds: int = 8,
    scenario: str = "case2",
) -> dict:
    """Compile the batched campaign program with XLA's defaults and with ``options``, fly
    both ``rounds`` times in alternation; returns, under ``default`` and ``with_options``,
    the compile times and the per-run-step times (best and median); ``speedup`` (default's
    best over the options' best; above 1: the options are faster), ``compile_ratio``
    (options' compile over default's), ``bit_identical`` and the attitude histories'
    largest difference relative to their scale."""
    import jax

    from benchmarks.workloads import campaign_inputs, campaign_run, closed_loop_inputs

    loop = closed_loop_inputs(scenario_with(scenario, duration_s), controller)
    if loop.realism is not None:
        raise ValueError("compare_options: scenarios with non-ideal components are not batched here")
    scales, states = campaign_inputs(loop.x0, batch, "float64")
    lowered = jax.jit(jax.vmap(campaign_run(loop))).lower(scales, states)
    n_steps = loop.spec.n_blocks * loop.spec.save_every
    variants: dict[str, dict] = {}
    for name, opts in (("default", None), ("with_options", dict(options))):
        t0 = time.perf_counter()
        compiled = lowered.compile(opts) if opts else lowered.compile()
        compile_s = time.perf_counter() - t0
        status, attitude = jax.block_until_ready(compiled(scales, states))
        variants[name] = {
            "compiled": compiled,
            "compile_s": compile_s,
            "completed": int(np.sum(np.asarray(status) == 0)),
            "attitude": np.asarray(attitude),
        }
    times = alternating({name: partial(v["compiled"], scales, states) for name, v in variants.items()}, rounds)
    a, b = variants["default"]["attitude"], variants["with_options"]["attitude"]
    scale = float(np.max(np.abs(a))) or 1.0
    out: dict = {
        "scenario": scenario,
        "controller": controller,
        "batch": batch,
        "duration_s": duration_s,
        "rounds": rounds,
        "compiler_options": dict(options),
        "bit_identical": bool(np.array_equal(a, b)),
        "attitude_max_difference_of_scale": float(np.max(np.abs(a - b))) / scale,
    }
    for name, v in variants.items():
        per_step = np.asarray(times[name]) / (n_steps * batch)
        out[name] = {
            "compile_s": v["compile_s"],
            "completed": v["completed"],
            "best_us_per_run_step": float(per_step.min() * 1e6),
            "median_us_per_run_step": float(np.median(per_step) * 1e6),
        }
    d, o = out["default"], out["with_options"]
    out["speedup"] = d["best_us_per_run_step"] / o["best_us_per_run_step"]
    out["speedup_median"] = d["median_us_per_run_step"] / o["median_us_per_run_step"]
    out["compile_ratio"] = o["compile_s"] / d["compile_s"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compiler_options", description=__doc__.splitlines()[0])
    ap.add_argument("--option", action="append", required=True, metavar="NAME=VALUE", help="an XLA option (repeatable)")
    ap.add_argument("--controller", default="cafhc")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--duration", type=float, default=0.2, help="seconds of flight per run (default 0.2)")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--json", default=None, help="write the result to this file")
    args = ap.parse_args(argv)
    try:
        options = dict(parse_option(o) for o in args.option)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.batch < 1 or args.rounds < 1 or not args.duration > 0:
        print("error: --batch and --rounds must be >= 1 and --duration > 0", file=sys.stderr)
        return 2
    import jax

    try:
        r = compare_options(options, args.controller, args.batch, args.duration, args.rounds)
    except jax.errors.JaxRuntimeError as exc:  # XLA refuses an option it does not know, or its value
        print(f"error: --option {', '.join(args.option)}: XLA refused it: {exc}", file=sys.stderr)
        return 2
    d, o = r["default"], r["with_options"]
    print(f"{r['scenario']} with {r['controller']}, batch {r['batch']}, {r['duration_s']:g} s, {r['compiler_options']}")
    print(f"  compile: default {d['compile_s']:.2f} s, options {o['compile_s']:.2f} s (ratio {r['compile_ratio']:.2f})")
    print(
        f"  us per run-step, best / median: default {d['best_us_per_run_step']:.3f} / "
        f"{d['median_us_per_run_step']:.3f}, options {o['best_us_per_run_step']:.3f} / "
        f"{o['median_us_per_run_step']:.3f}; speed-up {r['speedup']:.2f} (median {r['speedup_median']:.2f})"
    )
    print(
        f"  runs completed: default {d['completed']}, options {o['completed']} of {r['batch']}; "
        f"histories {'bit-identical' if r['bit_identical'] else 'differ'}: largest attitude difference "
        f"{r['attitude_max_difference_of_scale']:.2e} of its scale"
    )
    if args.json:
        write_report(r, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

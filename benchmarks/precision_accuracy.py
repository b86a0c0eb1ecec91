"""float32 against float64 (docs/precision.md): how many digits each flight keeps.

    python -m benchmarks.precision_accuracy [--json FILE] [--quick]
    python -m benchmarks.precision_accuracy --markdown FILE    # docs/precision.md's tables

1. NASA's NESC check cases 1-16 (round rotating WGS-84 Earth), each flown in both
   arithmetics: the number of variables within the NASA tools' spread, and the largest
   float32 - float64 difference of a few variables. A scenario file refuses float32 on a
   round Earth (``rlvsim.scenario.schema.float32_refusal``); this measurement, which is
   the reason for that refusal, flies the loop prepared in float64 with its
   ``spec.precision`` set to float32.
2. The paper's cases 1 and 2 (flat Earth) with CAFHC and PID, 25 s: the workbench's
   metrics (``rlvsim.analysis.standard_metrics``, via ``rlvsim compare``'s table) of each
   channel in both arithmetics, and their relative difference.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def _nesc(case, precision: str):
    from rlvsim._pytree import replace
    from rlvsim.sim.closed_loop import run
    from rlvsim.sim.prepare import prepare
    from rlvsim.sim.result import result_of
    from rlvsim.verify.nesc import CHUNK_BLOCKS, case_scenario, nesc_columns

    scenario = case_scenario(case)
    name = "daveml" if scenario.controller_section("daveml") is not None else "none"
    loop = prepare(scenario, name, chunk_blocks=CHUNK_BLOCKS if name == "daveml" else 0)
    loop = replace(loop, spec=loop.spec._replace(precision=precision))
    result = result_of(loop, run(loop))
    return result, (nesc_columns(result.dataset) if result.completed else None)


def nesc_cases(cases) -> dict:
    from rlvsim.verify.reference import case_key, compare_to_reference

    out: dict = {}
    frames: dict = {}
    for precision in ("float64", "float32"):  # one precision after the other: JAX's caches clear once
        for case in cases:
            result, frame = _nesc(case, precision)
            row: dict = {"status": result.status.name}
            if frame is not None:
                comps = compare_to_reference(case, frame)
                row.update(within=sum(c.passed for c in comps), compared=len(comps))
                frames[precision, case_key(case)] = frame
            out.setdefault(case_key(case), {})[precision] = row
    from rlvsim.verify.reference import ANGLE_VARIABLES, wrap_deg

    for key, rows in out.items():
        a, b = frames.get(("float64", key)), frames.get(("float32", key))
        if a is not None and b is not None:
            diff = {}
            for c in a.columns:
                if c in b.columns and np.issubdtype(a[c].dtype, np.number):
                    d = b[c].to_numpy() - a[c].to_numpy()
                    diff[c] = float(np.nanmax(np.abs(wrap_deg(d) if c in ANGLE_VARIABLES else d)))
            rows["max_abs_difference"] = diff
    return out


def paper_metrics(duration: float | None = None) -> list[dict]:
    from rlvsim.analysis.compare import compare
    from rlvsim.scenario import load_scenario

    rows = []
    # the workbench's window starts at 2 s; a run too short for it (a smoke test) starts it halfway
    t_start = 2.0 if duration is None or duration > 4.0 else duration / 2.0
    for name in ("case1", "case2"):
        sc = load_scenario(name)
        if duration is not None:
            sc = sc.with_duration(duration)
        tables = {
            p: compare([sc.with_precision(p)], ["cafhc", "pid"], t_start=t_start).metrics
            for p in ("float64", "float32")
        }
        a, b = tables["float64"], tables["float32"]
        for col in ("ise", "iae", "itae", "max_abs_error", "rms_error", "total_variation"):
            if col not in a.columns:
                continue
            x, y = a[col].to_numpy(dtype=float), b[col].to_numpy(dtype=float)
            rel = np.abs(y - x) / np.maximum(np.abs(x), 1e-300)
            rows.append({"scenario": name, "metric": col, "max_relative_difference": float(np.nanmax(rel))})
    return rows


def markdown(result: dict) -> str:
    """The tables of docs/precision.md from a result of this script."""
    # pitch and roll: no wrap through +-180 deg in these cases (yaw and longitude do, in case 16)
    pick = (
        "altitudeMsl_ft",
        "eulerAngle_deg_Pitch",
        "eulerAngle_deg_Roll",
        "bodyAngularRateWrtEi_deg_s",
        "trueAirspeed_nmi_h",
    )
    lines = [
        "| case | within the NASA tools' spread, float64 | float32 | of | altitude (ft) | pitch (deg) | roll (deg) "
        "| body rates (deg/s) | true airspeed (kt) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for case, rows in result["nesc"].items():
        a, b = rows["float64"], rows["float32"]
        d = rows.get("max_abs_difference", {})
        worst = [max((v for c, v in d.items() if c.startswith(name)), default=float("nan")) for name in pick]
        lines.append(
            f"| {case} | {a.get('within', a['status'])} | {b.get('within', b['status'])} | {a.get('compared', '')} | "
            + " | ".join(f"{w:.3g}" for w in worst)
            + " |"
        )
    lines += ["", "| scenario | metric | largest relative difference, float32 against float64 |", "|---|---|---:|"]
    for r in result["paper"]:
        lines.append(f"| {r['scenario']} | {r['metric']} | {r['max_relative_difference']:.2g} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--quick", action="store_true", help="two NESC cases and 3-s paper runs")
    ap.add_argument(
        "--markdown", metavar="FILE", help="print docs/precision.md's tables from a result file; fly nothing"
    )
    args = ap.parse_args(argv)
    if args.markdown:
        with open(args.markdown) as f:
            sys.stdout.write(markdown(json.load(f)) + "\n")
        return 0
    from rlvsim.verify.reference import ALL_CASES

    result = {
        "nesc": nesc_cases(ALL_CASES[:2] if args.quick else ALL_CASES),
        "paper": paper_metrics(3.0 if args.quick else None),
    }
    text = json.dumps(result, indent=1)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

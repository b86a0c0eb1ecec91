"""The tables of ``tuned/``: each tuned controller's held-out cost before and after, and
every method's result at the one budget, printed as Markdown from the files that
``rlvsim tune`` wrote (``heldout.csv``, ``convergence.csv``, ``timing.json``).

    python scripts/tuned_summary.py [tuned/case2_mismatch]          # print the tables
    python scripts/tuned_summary.py --check docs/tuning.md          # the page shows them

docs/tuning.md ("Tuned gains in the repository") holds this script's output between the
markers ``<!-- tuned-summary: begin -->`` and ``<!-- tuned-summary: end -->``;
tests/test_tuned_files.py checks that it is the output for the files in the repository.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "tuned" / "case2_mismatch"
BEGIN, END = "<!-- tuned-summary: begin -->", "<!-- tuned-summary: end -->"
#: the order of the tables' rows
ORDER = ("cafhc", "afhc", "ndi", "smc", "backstepping", "pid", "lqr")


def _g(x: float) -> str:
    return f"{x:.4g}"


def folders(root: Path) -> list[Path]:
    done = ("tune.json", "timing.json", "heldout.csv", "convergence.csv")  # a folder whose command has finished
    found = {p.name: p for p in sorted(root.iterdir()) if all((p / f).is_file() for f in done)}
    return [found[n] for n in ORDER if n in found] + [p for n, p in found.items() if n not in ORDER]


def heldout_table(root: Path) -> str:
    lines = [
        "| controller | gradient | coordinates | held-out cost, shipped | tuned | ratio "
        "| worst held-out run, shipped / tuned | failed runs, shipped / tuned |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for d in folders(root):
        timing = json.loads((d / "timing.json").read_text())  # as the tuning set them
        n, mode = timing["coordinates"], timing["gradient_mode"]
        held = pd.read_csv(d / "heldout.csv")
        mean = held.groupby("gains")["cost"].mean()
        worst = held.groupby("gains")["cost"].max()
        failed = held.assign(f=held["status"] != 0).groupby("gains")["f"].sum()
        lines.append(
            f"| {d.name} | {mode} | {n} | {_g(mean['shipped'])} | "
            f"{_g(mean['tuned'])} | {_g(mean['tuned'] / mean['shipped'])} | "
            f"{_g(worst['shipped'])} / {_g(worst['tuned'])} | "
            f"{int(failed['shipped'])} / {int(failed['tuned'])} |"
        )
    return "\n".join(lines)


def methods_table(root: Path) -> str:
    lines = [
        "| controller | method | simulations | gradients | wall time (s) | best training cost | its held-out cost |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for d in folders(root):
        conv = pd.read_csv(d / "convergence.csv")
        held = pd.read_csv(d / "heldout.csv").groupby("gains")["cost"].mean()
        written = conv["method"].iloc[0]  # the section's method runs first
        for method, h in conv.groupby("method", sort=False):
            last = h.iloc[-1]
            label = "tuned" if method == written else f"best of {method}"
            lines.append(
                f"| {d.name} | {method}{' (written)' if method == written else ''} | {int(last['simulation'])} | "
                f"{int(last['gradients'])} | {last['wall_s']:.0f} | {_g(last['best_cost'])} | "
                f"{_g(held[label]) if label in held else '-'} |"
            )
    return "\n".join(lines)


def summary(root: Path) -> str:
    head = (
        "Held-out cost (the mean over the held-out runs, deg^2 s; the training cost is the mean over the runs "
        "tuning flew):"
    )
    return f"{head}\n\n{heldout_table(root)}\n\nEvery method at the one budget:\n\n{methods_table(root)}"


def shown(page: Path) -> str:
    text = page.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{page}: no {BEGIN} ... {END} block")
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--check", type=Path, help="a page whose tuned-summary block must be this output")
    args = ap.parse_args(argv)
    text = summary(args.root)
    if args.check is not None:
        if shown(args.check) != text:
            print(f"{args.check}: the tuned-summary block differs from the files in {args.root}", file=sys.stderr)
            return 1
        return 0
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

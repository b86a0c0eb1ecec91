"""Helpers shared by the workloads and the peers."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = Path(__file__).resolve().parent / "scenarios"


def scenario_with(name_or_path: str | Path, duration: float | None = None):
    """Load a scenario (shipped name or path), optionally with another ``duration`` (s).

    Scenario models are frozen, so a shorter run is made from the file's data with
    ``[simulation] duration`` replaced; everything else is validated as usual.
    """
    from rlvsim.config import load_toml
    from rlvsim.scenario import resolve_scenario_path, scenario_from_dict

    path = resolve_scenario_path(name_or_path)
    data = load_toml(path)
    if duration is not None:
        data.setdefault("simulation", {})["duration"] = {"value": float(duration), "unit": "s"}
    return scenario_from_dict(data, base_dir=path.parent, source=str(path))


def write_report(report: dict, path: str | Path, console=None, verb: str = "wrote") -> Path:
    """Write a benchmark report as indented JSON (its folder made), and say so on ``console``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    if console is not None:
        console.print(f"{verb} {path}")
    return path


def alternating(calls: dict[str, Callable[[], object]], rounds: int) -> dict[str, list[float]]:
    """Wall times (s) of each call over ``rounds`` rounds in one process, every round calling
    them all in turn and each round the order reversed, so that a drift of the machine falls
    on all alike (each call's result waited for with ``jax.block_until_ready``)."""
    import jax

    names = list(calls)
    times: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names if r % 2 == 0 else names[::-1]:
            t0 = time.perf_counter()
            jax.block_until_ready(calls[name]())
            times[name].append(time.perf_counter() - t0)
    return times

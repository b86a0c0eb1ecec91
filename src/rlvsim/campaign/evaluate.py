"""Evaluating controllers on a suite: every case a campaign, every run kept, then ablations.

``evaluate(suite, controllers, out)`` flies each (entry, level) of the suite as one
campaign (``Suite.campaign``) into its own resumable store under ``out/stores``: batched
runs, on Dask or in this process, with progress. A run that fails keeps its status and
counts as a failure; none is dropped. For every entry flown at two or more levels, the
levels that have components are then flown again with one component switched off at a
time (``out/ablation``), with the same random numbers for every other component (each
component draws from its own stream of the case's seed), so the change a component
makes is measured, not guessed. ``rlvsim.analysis.scorecard`` reduces the stores to the
scorecard, the ranking and the report.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rlvsim.campaign.execute import run_campaign
from rlvsim.campaign.suite import Suite, load_suite
from rlvsim.config import InputError

#: a level's keys that are not components
_NOT_COMPONENTS = ("seed", "off")


@dataclasses.dataclass
class CaseStore:
    """One campaign of an evaluation: its entry, level, the component switched off (None:
    the level as given), and its store."""

    entry: str
    level: str
    without: str | None
    store: str
    wall_s: float
    #: the arithmetic its runs were flown in (``rlvsim.sim.precision``)
    precision: str = "float64"


@dataclasses.dataclass
class Evaluation:
    suite: str
    controllers: list[str]
    out: str
    cases: list[CaseStore]
    wall_s: float
    runs: int
    #: the arithmetic of its cases: one precision, or those of its cases (``float64, float32``)
    precision: str = "float64"

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2)


def _store_name(entry: str, level: str, without: str | None = None) -> str:
    return f"{entry}@{level}" + (f"-without-{without}" if without else "") + ".zarr"


def components_of(level_table: dict) -> list[str]:
    """The components a level switches on, in the order of its table."""
    off = level_table.get("off", [])
    return [k for k, v in level_table.items() if k not in _NOT_COMPONENTS and v and k not in off]


def parameter_labels(controller_params: Mapping[str, str | Path] | None) -> dict[str, str]:
    """``{NAME@TAG: FILE}`` of ``{NAME: FILE}`` (or of ``NAME=FILE`` strings): a tuned
    section stands beside the shipped gains, labelled with its file's stem."""
    out = {}
    for name, file in (controller_params or {}).items():
        label = f"{name}@{Path(file).stem}"
        if label in out:
            raise InputError(f"--controller-params: {label} is given twice")
        out[label] = str(file)
    return out


def evaluate(
    suite: Suite | str,
    controllers: list[str],
    out,
    *,
    runs: int | None = None,
    workers: int | None = 0,
    scheduler: str | None = None,
    progress: bool = True,
    ablation: bool = True,
    ablation_runs: int | None = None,
    controller_params: Mapping[str, str | Path] | None = None,
    on_case: Callable[[CaseStore], None] | None = None,
) -> Evaluation:
    """Fly ``controllers`` (registered names or ``path/to/file.py:Class``) through every case
    of ``suite`` (a ``Suite``, a shipped name or a path) into stores under ``out``; then
    the ablations (``ablation``; ``ablation_runs``: the runs of each, default the case's).
    ``controller_params``: ``{NAME: FILE}``, NAME also flown with the parameters of FILE,
    beside its shipped ones, as ``NAME@<FILE's stem>``. Resumes: a case whose store is
    complete is not flown again. ``on_case(case)`` is called as each case's store is
    complete (the benchmarks keep each case's wall time across resumed runs with it)."""
    t0 = time.perf_counter()
    labels = parameter_labels(controller_params)
    controllers = list(controllers) + [k for k in labels if k not in controllers]
    if not isinstance(suite, Suite):
        suite = load_suite(suite, runs=runs)
    elif runs is not None:
        suite = Suite(suite.spec, suite.raw, suite.base_dir, suite.source, runs=runs)
    if not controllers or len(set(controllers)) != len(controllers):
        raise InputError("--controllers: give one or more distinct controllers")
    out = Path(out)
    (out / "stores").mkdir(parents=True, exist_ok=True)
    plan: list[tuple[Any, str, str | None, Any]] = []  # (entry, level, component switched off, campaign)
    for entry, level in suite.cases():
        plan.append((entry, level, None, suite.campaign(entry, level, controllers, controller_params=labels)))
    if ablation:
        ablation_runs = ablation_runs if ablation_runs is not None else suite.spec.suite.ablation_runs
        ab_suite = (
            suite
            if ablation_runs is None
            else Suite(suite.spec, suite.raw, suite.base_dir, suite.source, runs=ablation_runs)
        )
        for entry, level in suite.cases():
            if not suite.ablated(entry) or not suite.ablated_level(level):
                continue
            table = suite.levels[level]
            for comp in components_of(table):
                # switched off, not deleted: the same random numbers and, but for a plant-stage
                # component, the same compiled program as the level (rlvsim.realism.build_chain)
                reduced = {**table, "off": [*table.get("off", []), comp]}
                plan.append(
                    (
                        entry,
                        level,
                        comp,
                        ab_suite.campaign(entry, level, controllers, realism=reduced, controller_params=labels),
                    )
                )
    cases: list[CaseStore] = []
    cluster = None
    if workers != 0 and scheduler is None and plan:  # one local cluster for every campaign
        from rlvsim.campaign.execute import local_cluster

        cluster = local_cluster(workers)
        scheduler = cluster.scheduler_address
    try:
        _fly(plan, out, controllers, workers, scheduler, progress, cases, on_case)
    finally:
        if cluster is not None:
            cluster.close()
    ev = Evaluation(
        suite=suite.name,
        controllers=list(controllers),
        out=str(out),
        cases=cases,
        wall_s=time.perf_counter() - t0,
        runs=int(np.sum([c.runs for *_, c in plan])),
        precision=", ".join(dict.fromkeys(c.precision for c in cases)) or "float64",
    )
    (out / "evaluation.json").write_text(ev.to_json())
    return ev


def _fly(plan, out: Path, controllers, workers, scheduler, progress, cases, on_case=None):
    for i, (entry, level, without, campaign) in enumerate(plan):
        folder = out / ("stores" if without is None else "ablation")
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / _store_name(entry.name, level, without)
        if progress:
            what = f"{entry.name} at {level}" + (f" without {without}" if without else "")
            print(f"[{i + 1}/{len(plan)}] {what}: {campaign.runs} runs x {len(controllers)} controllers", flush=True)
        t = time.perf_counter()
        # a controller that cannot be set up for a case fails its runs there (Status.SETUP_FAILED), the rest fly
        run_campaign(campaign, path, workers=workers, scheduler=scheduler, progress=progress, keep_setup_errors=True)
        cases.append(
            CaseStore(
                entry=entry.name,
                level=level,
                without=without,
                store=str(path),
                wall_s=time.perf_counter() - t,
                precision=campaign.scenario.spec.simulation.precision,
            )
        )
        if on_case is not None:
            on_case(cases[-1])

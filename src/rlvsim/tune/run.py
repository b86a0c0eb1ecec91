"""``rlvsim tune``: tune a controller's gains over dispersed runs, judge them on held-out runs.

``tune(scenarios, controller, out, ...)`` builds the ``TuningProblem`` of the scenarios
(``runs`` dispersed runs each: campaign runs ``0 .. runs - 1``), minimises its cost with
``method`` and, beside it, with the other methods at the same budget of simulations
(``references``), and writes to ``out``:

- ``NAME.toml``: the tuned section (the best iterate of ``method``), every number with
  its unit, ready for ``--controller-params NAME=out/NAME.toml``; its header says the
  command that made it;
- ``convergence.csv`` and ``convergence.png``: every method's cost and best cost against
  its simulations, gradients and wall time;
- ``heldout.csv`` and ``heldout.md``: the cost and its terms on held-out runs (campaign
  runs ``heldout_first .. heldout_first + heldout - 1``, by default from ``runs`` on:
  runs tuning never saw), run by run and their
  mean, for the shipped gains, the tuned ones (``tuned``: the section written) and each
  reference method's best (``best of METHOD``);
- ``nominal.csv``: the workbench's standard metrics (``rlvsim compare``) of each scenario
  as given, undispersed, flown with the tuned section from ``NAME.toml``: what
  ``rlvsim compare SCENARIO --controllers NAME --controller-params NAME=out/NAME.toml``
  gives;
- ``timing.json``: the gradient's mode, the number of coordinates, and the first calls
  of the gradient and of the cost (tracing and compilation, before any method's clock
  starts);
- ``tune.json`` (the configuration: a rerun with another one is refused) and one
  ``state-METHOD.json`` per method: a command cut off goes on from the last simulation of
  each method (``rlvsim.tune.methods``).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from rlvsim.config import InputError
from rlvsim.tune.costs import TERMS, CostWeights
from rlvsim.tune.methods import METHODS, State, minimise
from rlvsim.tune.problem import TuningProblem

#: the shipped dispersion used when none is given: the paper's case 2 dispersed
#: (rlvsim/campaigns/case2_dispersed.toml: aerodynamics, mass and inertia, the entry state)
DEFAULT_DISPERSION = "case2_dispersed"


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """What ``tune`` computed: the problem, each method's ``State``, the tuned section,
    the held-out table (one row per run and gains), the files written and the timing of
    the compilation."""

    problem: TuningProblem
    states: dict[str, State]
    section: Any
    heldout: Any
    nominal: Any
    files: list[Path]
    #: the gradient's mode, the coordinates and the first calls' times (``timing.json``)
    timing: dict[str, Any] = dataclasses.field(default_factory=dict)


def _dispersion_source(dispersion: Any) -> Any:
    if dispersion is None:
        from rlvsim.campaign.spec import resolve_campaign_path

        return resolve_campaign_path(DEFAULT_DISPERSION)
    return dispersion


def _write_section(path: Path, name: str, section: Any, command: str) -> None:
    from rlvsim.control.tunable import section_table

    lines = [
        f"# [controllers.{name}] tuned by rlvsim tune; pass it as --controller-params {name}={path.name}",
        f"# made by: {command}",
    ]
    for key, value in section_table(section).items():
        if isinstance(value, dict):
            v = value["value"]
            text = "[" + ", ".join(repr(float(x)) for x in v) + "]" if isinstance(v, list) else repr(float(v))
            lines.append(f'{key} = {{ value = {text}, unit = "{value["unit"]}" }}')
        elif isinstance(value, bool):
            lines.append(f"{key} = {'true' if value else 'false'}")
        elif isinstance(value, (int, float)):
            lines.append(f"{key} = {value!r}")
        else:
            lines.append(f'{key} = "{value}"')
    path.write_text("\n".join(lines) + "\n")


def _convergence_figure(states: Mapping[str, State], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for method, st in states.items():
        sims = [r["simulation"] for r in st.history]
        best = [r["best_cost"] for r in st.history]
        wall = [r["wall_s"] for r in st.history]
        axes[0].semilogy(sims, best, marker=".", label=method)
        axes[1].semilogy(wall, best, marker=".", label=method)
    axes[0].set_xlabel("simulations")
    axes[1].set_xlabel("wall time (s)")
    for ax in axes:
        ax.set_ylabel("best cost")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("tuning: best cost against simulations and wall time, every method at one budget")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _heldout_rows(problem: TuningProblem, label: str, z: Any) -> list[dict[str, Any]]:
    rows = []
    flown = problem.case_terms(jnp.asarray(z))
    costs = problem.run_costs(jnp.asarray(z), flown)
    for case, terms, cost in zip(problem.cases, flown, costs, strict=True):
        n = np.atleast_1d(np.asarray(cost)).size
        for k in range(n):
            row = {"scenario": case.scenario.name, "gains": label, "run": int(np.atleast_1d(case.run_indices)[k])}
            row["cost"] = float(np.atleast_1d(np.asarray(cost))[k])
            for t in TERMS:
                row[t] = float(np.atleast_1d(np.asarray(terms[t]))[k])
            row["status"] = int(np.atleast_1d(np.asarray(terms["status"]))[k])
            rows.append(row)
    return rows


def tune(
    scenarios: Sequence[str | Path],
    controller: str,
    out: str | Path,
    params: Sequence[str] | None = None,
    method: str = "adam",
    iterations: int = 30,
    runs: int = 4,
    heldout: int = 16,
    heldout_first: int | None = None,
    dispersion: Any = None,
    seed: int = 20261224,
    weights: Mapping[str, float] | None = None,
    metrics_start: float = 2.0,
    reduction: str = "mean",
    references: bool = True,
    learning_rate: float = 0.05,
    gradient: str = "auto",
    progress: Callable[[str, int, int], None] | None = None,
    command: str | None = None,
) -> TuneResult:
    """Tune ``controller`` on ``scenarios`` (module docstring). ``iterations``: the budget
    of simulations of every method; ``dispersion``: a campaign file or name whose
    ``[[dispersion]]`` and ``[[fault]]`` tables disperse the runs (default the shipped
    ``case2_dispersed``); ``gradient``: ``auto``, ``forward`` or ``reverse``
    (``TuningProblem``); ``progress(label, done, total)`` after each simulation."""
    import pandas as pd

    if method not in METHODS:
        raise InputError(f"tune: --method {method!r}; allowed: {', '.join(METHODS)}")
    first_held = runs if heldout_first is None else heldout_first
    for name, value, low in (
        ("iterations", iterations, 1),
        ("runs", runs, 1),
        ("heldout", heldout, 1),
        ("heldout-first", first_held, runs),
    ):
        if not (isinstance(value, int) and value >= low):
            raise InputError(f"tune: --{name} {value!r}; allowed: a whole number >= {low}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    source = _dispersion_source(dispersion)
    config = {
        "scenarios": [str(s) for s in scenarios],
        "controller": controller,
        "params": list(params) if params is not None else None,
        "iterations": iterations,
        "runs": runs,
        # as given (a shipped name stays a name), so that the folder resumes from any checkout
        "dispersion": str(dispersion) if dispersion is not None else DEFAULT_DISPERSION,
        "seed": seed,
        "weights": dataclasses.asdict(CostWeights.of(weights)),
        "metrics_start": metrics_start,
        "reduction": reduction,
        "learning_rate": learning_rate,
        "gradient": gradient,
    }
    judging = {"heldout": heldout, "heldout_first": first_held}
    cfg_path = out / "tune.json"
    if cfg_path.exists():
        # the tuning must be the same; the judging (which held-out runs) may change: the
        # methods then resume at their budget and only the held-out runs are flown
        old = {k: v for k, v in json.loads(cfg_path.read_text()).items() if k not in judging}
        if old != config:
            diff = sorted(k for k in config if old.get(k) != config[k])
            raise InputError(
                f"{out}: holds a tuning of another configuration ({', '.join(diff)} differ); "
                "allowed: the same command to resume it, or another --out"
            )
    cfg_path.write_text(json.dumps({**config, **judging}, indent=2))
    common = dict(
        params=params,
        dispersion=source,
        seed=seed,
        weights=weights,
        metrics_start=metrics_start,
        reduction=reduction,
        gradient=gradient,
    )
    problem = TuningProblem(scenarios, controller, runs=runs, first_run=0, **common)
    name = problem.name
    # compile the flight and its gradient before any method starts its clock, so that
    # every method's wall time is its simulations' alone (timing.json: the compilation)
    import time

    import jax

    t0 = time.perf_counter()
    z0 = jnp.asarray(problem.initial())
    jax.block_until_ready(problem.compiled[1](z0))
    t1 = time.perf_counter()
    jax.block_until_ready(problem.compiled[0](z0))
    t2 = time.perf_counter()
    timing = {
        "gradient_mode": problem.gradient,
        "coordinates": int(z0.size),
        "gradient_first_call_s": t1 - t0,
        "cost_first_call_s": t2 - t1,
    }
    (out / "timing.json").write_text(json.dumps(timing, indent=2))
    methods = [method, *[m for m in METHODS if m != method]] if references else [method]
    states: dict[str, State] = {}
    total = iterations * len(methods) + 2
    done = 0
    for m in methods:
        path = out / f"state-{m}.json"
        state = State.load(path) if path.exists() else None

        def saved(st: State, m: str = m, path: Path = path, offset: int = done) -> None:
            st.save(path)
            if progress is not None:
                progress(
                    f"{m}: simulation {st.simulations}, best cost {st.best_cost:.4g}", offset + st.simulations, total
                )

        states[m] = minimise(problem, m, iterations, state=state, learning_rate=learning_rate, on_simulation=saved)
        states[m].save(path)
        done += iterations
    files = [cfg_path, out / "timing.json", *(out / f"state-{m}.json" for m in methods)]
    rows = [{"method": m, **r} for m, st in states.items() for r in st.history]
    conv = pd.DataFrame(rows)
    conv.to_csv(out / "convergence.csv", index=False)
    _convergence_figure(states, out / "convergence.png")
    files += [out / "convergence.csv", out / "convergence.png"]
    section = problem.section(states[method].best_z)
    toml_path = out / f"{name}.toml"
    _write_section(toml_path, name, section, command or " ".join(shlex.quote(a) for a in sys.argv))
    files.append(toml_path)
    # held-out runs: campaign runs the tuning never saw, shipped gains against tuned
    held = TuningProblem(scenarios, controller, runs=heldout, first_run=first_held, **common)
    if progress is not None:
        progress("held-out runs", done, total)
    # the section written ("tuned", the best of ``method``) and, beside it, every other
    # method's best at the same budget: the held-out runs judge them all alike
    rows = _heldout_rows(held, "shipped", held.initial()) + _heldout_rows(held, "tuned", states[method].best_z)
    for m in methods[1:]:
        rows += _heldout_rows(held, f"best of {m}", states[m].best_z)
    table = pd.DataFrame(rows)
    table.to_csv(out / "heldout.csv", index=False)
    mean = table.groupby(["scenario", "gains"], sort=False)[["cost", *TERMS]].mean()
    failed = table.assign(failed=table["status"] != 0).groupby(["scenario", "gains"], sort=False)["failed"].sum()
    from rlvsim.analysis.metrics import to_markdown

    summary = mean.assign(failed_runs=failed).reset_index()
    (out / "heldout.md").write_text(
        f"# {name}: the mean over held-out runs {first_held}..{first_held + heldout - 1} (tuning flew runs "
        f"0..{runs - 1}), shipped and tuned gains\n\n" + to_markdown(summary)
    )
    files += [out / "heldout.csv", out / "heldout.md"]
    # the undispersed scenarios with the tuned file, as rlvsim compare flies them
    from rlvsim.analysis.compare import compare, write_metrics_csv

    if progress is not None:
        progress("nominal runs with the tuned gains", done + 1, total)
    nominal: Any = compare(list(scenarios), [controller], t_start=metrics_start, params={controller: toml_path}).metrics
    write_metrics_csv(nominal, out / "nominal.csv")  # as rlvsim compare writes its metrics.csv
    files.append(out / "nominal.csv")
    return TuneResult(
        problem=problem, states=states, section=section, heldout=table, nominal=nominal, files=files, timing=timing
    )

"""``rlvsim compare``: any controllers on the same scenarios, with the standard metrics.

Every scenario is flown with every controller (registered names, or
``path/to/file.py:ClassName``). ``NAME@TAG`` in the list is NAME flown with the parameters
given for ``NAME@TAG`` (``params``), so that shipped and tuned gains stand in one table
(``--controllers ndi,ndi@tuned --controller-params ndi@tuned=FILE``). Written to ``out``:

* one NetCDF per (scenario, controller): ``<scenario>_<controller>.nc``;
* ``metrics.csv`` and ``metrics.md``: one row per scenario, controller and channel with
  the columns of :data:`COLUMNS` (definitions, units and NaN rules: docs/metrics.md); a
  column with a unit is headed ``name (unit)``, e.g. ``iae (deg s)`` (:func:`read_metrics`
  reads the file back);
* overlay figures per scenario: attitude, error and deflections of every controller;
* ``report.html``, self-contained.

Step metrics (settling time, overshoot) apply to a channel whose ``[reference]`` is an
offset plus one step or one doublet (of the doublet, its last jump back to the
offset); elsewhere they are NaN with the reason ``not a step reference``.

The metrics DataFrames carry their units: ``attrs["units"]``, column -> unit (:data:`UNITS`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from rlvsim.analysis.run_table import (  # noqa: F401  (the table of one run, re-exported)
    COLUMN_SOURCE,
    COLUMNS,
    NO_SCENARIO,
    NOT_A_STEP,
    UNITS,
    metrics_of,
    step_specs,
    with_units,
)


@dataclasses.dataclass(frozen=True)
class Comparison:
    """What :func:`compare` returns.

    ``metrics``: the :data:`COLUMNS` table (pandas DataFrame, ``attrs["units"]``);
    ``runs``: scenario name -> controller name -> the run's ``xarray.Dataset``;
    ``files``: the paths written (empty without ``out``)."""

    metrics: object  # pandas.DataFrame
    runs: dict
    files: tuple[Path, ...] = ()


def compare(
    scenarios: Sequence,
    controllers: Sequence[str],
    out=None,
    t_start: float = 2.0,
    progress: Callable[[str], None] | None = None,
    params: Mapping[str, Mapping[str, Any] | str | Path] | None = None,
    precision: str | None = None,
) -> Comparison:
    """Fly each scenario (shipped name, path or ``Scenario``) with each controller.

    ``params``: controller -> its parameters (dict or TOML path), instead of the scenarios'
    ``[controllers.<name>]``. ``precision``: the runs' arithmetic, ``float64`` or
    ``float32`` (default: each scenario's; docs/precision.md); the metrics'
    ``attrs["precision"]`` is scenario name -> the arithmetic it was flown in.
    ``progress(label)`` is called before each run. With ``out``, writes the files listed
    in the module docstring. Returns a :class:`Comparison`."""
    import pandas as pd

    from rlvsim.config import InputError
    from rlvsim.scenario import Scenario, load_scenario
    from rlvsim.sim.run import simulate

    loaded = [s if isinstance(s, Scenario) else load_scenario(s) for s in scenarios]
    if precision is not None:
        loaded = [sc.with_precision(precision) for sc in loaded]
    for sc in loaded:
        if not 0.0 <= t_start < sc.spec.simulation.duration:
            raise InputError(
                f"{sc.source}: --t-start: the metrics window must start inside the run "
                f"(0 <= t_start < {sc.spec.simulation.duration:g} s), got {t_start:g} s"
            )
        if not sc.has_reference:
            raise InputError(
                f"{sc.source}: the scenario has no attitude reference ([reference] or [command.*]); "
                "compare flies closed loops"
            )
    runs: dict[str, dict] = {}
    frames, files = [], []
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    from rlvsim.control.registry import labelled as flies

    params = dict(params or {})
    labelled = {ctrl: flies(ctrl, params) for ctrl in controllers}
    for sc in loaded:
        runs[sc.name] = {}
        for ctrl in controllers:
            if progress:
                progress(f"{sc.name} with {ctrl}")
            result = simulate(sc, labelled[ctrl], params.get(ctrl))
            if labelled[ctrl] != ctrl:  # NAME@TAG: the same law with other parameters, beside NAME
                ds = result.dataset.assign_attrs(controller=ctrl)
                result = dataclasses.replace(result, dataset=ds, controller=ctrl)
            runs[sc.name][result.controller] = result.dataset
            frames.append(metrics_of(result.dataset, sc, t_start))
            if out is not None:
                files.append(result.to_netcdf(out / f"{sc.name}_{result.controller}.nc"))
    metrics = with_units(pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=COLUMNS))
    metrics.attrs["precision"] = {sc.name: sc.spec.simulation.precision for sc in loaded}
    if out is not None:
        if progress:
            progress("figures and report")
        files += write_outputs(metrics, runs, out)
    return Comparison(metrics=metrics, runs=runs, files=tuple(files))


def _markdown(metrics) -> str:
    from rlvsim.analysis.metrics import format_value

    head = [f"{c} ({UNITS[c]})" if c in UNITS else c for c in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for row in metrics[COLUMNS].itertuples(index=False):
        lines.append("| " + " | ".join(format_value(v).replace("|", "\\|") for v in row) + " |")
    return "\n".join(lines) + "\n"


def csv_header(column: str) -> str:
    """The metrics.csv heading of a column: ``name (unit)`` where it has a unit, else ``name``."""
    return f"{column} ({UNITS[column]})" if column in UNITS else column


def write_metrics_csv(metrics, path) -> Path:
    """Write the :data:`COLUMNS` of ``metrics`` to ``path``, full precision, headed by
    :func:`csv_header` (one header row; every other row is a run's channel)."""
    path = Path(path)
    metrics[COLUMNS].rename(columns=csv_header).to_csv(path, index=False)
    return path


def read_metrics(path):
    """A ``metrics.csv`` of :func:`write_metrics_csv` back as the :data:`COLUMNS` DataFrame
    (plain column names, text columns as strings, ``""`` where empty), with
    ``attrs["units"]`` from the headings."""
    import re

    import pandas as pd

    text = [c for c in COLUMNS if c not in UNITS]
    table = pd.read_csv(path, dtype={c: str for c in text})
    names, units = {}, {}
    for head in table.columns:
        m = re.fullmatch(r"(.+?) \((.+)\)", str(head))
        names[head] = m.group(1) if m else str(head)
        if m:
            units[m.group(1)] = m.group(2)
    table = table.rename(columns=names)
    for col in text:
        if col in table:
            table[col] = table[col].fillna("")
    table.attrs["units"] = units
    return table


def write_outputs(metrics, runs: dict, out: Path) -> list[Path]:
    """metrics.csv/.md, the overlay figures and report.html in ``out``."""
    from rlvsim.analysis.plots import DPI, figure_attitude, figure_deflection, figure_error
    from rlvsim.analysis.report import write_report

    csv_path, md_path = out / "metrics.csv", out / "metrics.md"
    write_metrics_csv(metrics, csv_path)
    md_path.write_text(_markdown(metrics), encoding="utf-8")
    figures = []
    for scenario, by_ctrl in runs.items():
        for kind, build in (("attitude", figure_attitude), ("error", figure_error), ("deflection", figure_deflection)):
            fig = build(by_ctrl, scenario)
            path = out / f"{scenario}_{kind}.png"
            fig.savefig(path, dpi=DPI)
            figures.append(path)
    shown = metrics[COLUMNS].rename(columns={c: f"{c} ({UNITS[c]})" for c in UNITS})
    flown_in = metrics.attrs.get("precision", {})
    arithmetic = ", ".join(dict.fromkeys(flown_in.values())) if flown_in else "float64"
    notes = (
        "Every scenario flown with every controller; metrics per channel over t >= the window start "
        "(docs/metrics.md). Deflection metrics are judged on the commanded deflection, before the "
        "actuator's limiter. NaN where a metric does not apply; the `reason` column says why. "
        f"Flown in {arithmetic} (docs/precision.md)."
    )
    report = write_report(
        out,
        figures,
        shown,
        notes_md=notes,
        title="rlvsim compare: " + ", ".join(sorted({c for r in runs.values() for c in r})),
    )
    return [csv_path, md_path, *figures, report]

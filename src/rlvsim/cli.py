"""The ``rlvsim`` command line."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

import click
from typer.core import TyperGroup

from rlvsim.config import InputError, output_path


def _error_lines(exc: InputError) -> list[str]:
    return [f"error: {line}" for line in exc.lines()]


class _Guarded(TyperGroup):
    """The top-level command: a refused input prints ``error: FILE: field: ...`` lines and
    exits with status 2; any other exception prints one line and exits with 1 (with
    ``--debug``: the traceback)."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (typer.Exit, typer.Abort, click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except InputError as exc:
            for line in _error_lines(exc):
                err_console.print(line, highlight=False, markup=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except Exception as exc:  # an internal error, not the user's input
            if ctx.params.get("debug"):
                raise
            text = " ".join(str(exc).split())[:300]
            err_console.print(f"error: internal error: {type(exc).__name__}: {text}; rerun with --debug for the "
                              "traceback, and please report it", highlight=False, markup=False, soft_wrap=True)
            raise typer.Exit(1) from None


app = typer.Typer(add_completion=False, no_args_is_help=True, cls=_Guarded, pretty_exceptions_show_locals=False,
                  help="rlvsim: reentry RLV attitude control, verified 6-DoF simulation.")
verify_app = typer.Typer(no_args_is_help=True, help="Verify the simulator against reference data.")
app.add_typer(verify_app, name="verify")
campaign_app = typer.Typer(no_args_is_help=True, help="Dispersion campaigns: run, replay a run, report.")
app.add_typer(campaign_app, name="campaign")
console = Console()
err_console = Console(stderr=True)


def _version(value: bool):
    if value:
        from importlib.metadata import version

        console.print(f"rlvsim {version('rlvsim')}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an internal error."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    """rlvsim: reentry RLV attitude control, verified 6-DoF simulation."""
    from rlvsim._cache import enable_compilation_cache

    enable_compilation_cache()  # compiled programs persist across commands ($RLVSIM_CACHE_DIR)


def _fail(message: str | InputError, code: int = 2):
    """Print ``error: ...`` (one line per problem; messages may hold [sections]) and exit."""
    lines = _error_lines(message) if isinstance(message, InputError) else [f"error: {message}"]
    for line in lines:
        err_console.print(line, highlight=False, markup=False, soft_wrap=True)
    raise typer.Exit(code)


@app.command("run")
def run_command(
    scenario: str = typer.Argument(..., help="Scenario: a TOML path or a shipped name (see `rlvsim list`)."),
    controller: str = typer.Option("cafhc", "--controller", "-c",
                                   help="Controller: cafhc, afhc, or none (open loop, the scenario's schedule)."),
    out: Path = typer.Option(Path("results"), "--out", "-o", help="Output folder."),
):
    """Simulate a scenario and write DIR/<scenario>_<controller>.nc."""
    from rlvsim.scenario import load_scenario
    from rlvsim.control.registry import controller_names
    from rlvsim.sim.run import simulate

    if controller not in controller_names():
        _fail(f"--controller: unknown controller {controller!r}; allowed: {', '.join(controller_names())}")
    try:
        sc = load_scenario(scenario)
        if controller != "none" and sc.spec.cafhc is None:
            controller = "none" if sc.spec.open_loop is not None else controller
        with console.status(f"simulating {sc.name} with {controller} ..."):
            result = simulate(sc, controller)
    except InputError as exc:
        _fail(exc)
    path = result.to_netcdf(output_path(out, sc.name, controller, suffix=".nc"))
    if controller != "none":
        fig = result.plot()
        fig.savefig(output_path(out, sc.name, controller, suffix=".png"), dpi=120)
    style = "green" if result.completed else "yellow"
    when = "" if result.completed else f" at t = {result.t_fail:.4f} s"
    console.print(f"[{style}]{result.status.description}{when}[/]; wrote {path}")
    if not result.completed:
        raise typer.Exit(1)


@app.command("reproduce")
def reproduce_command(
    out: Path = typer.Option(Path("results/paper"), "--out", "-o", help="Output folder."),
):
    """Reproduce the paper: both flight cases with CAFHC and AFHC, Figures 3-8, metrics, report."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from rlvsim.analysis.metrics import metrics_table, to_markdown, write_metrics
    from rlvsim.analysis.plots import paper_figures
    from rlvsim.analysis.report import write_report
    from rlvsim.sim.run import simulate

    runs: dict[str, dict] = {"case1": {}, "case2": {}}
    jobs = [(case, ctrl) for case in runs for ctrl in ("cafhc", "afhc")]
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=console, transient=True) as progress:
        task = progress.add_task("simulating", total=len(jobs))
        for case, ctrl in jobs:
            progress.update(task, description=f"{case} with {ctrl.upper()}")
            try:
                result = simulate(case, ctrl)
            except InputError as exc:
                _fail(exc)
            result.to_netcdf(output_path(out, case, ctrl, suffix=".nc"))
            runs[case][ctrl] = result.dataset
            progress.advance(task)
    figures = paper_figures(runs["case1"], runs["case2"], out)
    table = metrics_table([ds for case in runs.values() for ds in case.values()])
    csv_path, md_path = write_metrics(table, out)
    notes = (Path(__file__).parent / "reproduce_notes.md").read_text()
    report = write_report(out, [f for f in figures if f.suffix == ".png"], table, notes_md=notes,
                          title="rlvsim: reproduction of Mao et al., CAFHC vs AFHC")
    console.print(to_markdown(table))
    console.print(f"wrote {len(figures)} figure files, {csv_path.name}, {md_path.name} and {report} in {out}")


@app.command("list")
def list_command():
    """List the shipped vehicles and scenarios."""
    from rlvsim.scenario import shipped_scenarios
    from rlvsim.vehicle import available_vehicles

    console.print("[bold]vehicles:[/] " + ", ".join(available_vehicles()))
    console.print("[bold]scenarios:[/] " + ", ".join(shipped_scenarios()))
    console.print("[bold]NESC check cases:[/] nesc_case_01 .. nesc_case_10 (`rlvsim verify nesc`)")
    from rlvsim.campaign.spec import shipped_campaigns

    console.print("[bold]campaigns:[/] " + ", ".join(shipped_campaigns()))


def _fmt(x: float) -> str:
    return f"{x:.3g}"


@verify_app.command("nesc")
def verify_nesc(
    case: Optional[int] = typer.Option(None, "--case", help="One check case, 1..10 (default: all)."),
    out: Path = typer.Option(Path("results/nesc"), "--out", "-o", help="Folder for nesc_case_NN.csv."),
):
    """Fly NASA's NESC atmospheric check cases 1-10 and compare with the NASA tools."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from rlvsim.verify.nesc import ASSERTED_VARIABLES, verify_case
    from rlvsim.verify.reference import NESC_CASES

    if case is not None and case not in NESC_CASES:
        _fail(f"--case: {case} is not an NESC check case; allowed: 1..10")
    cases = [case] if case is not None else list(NESC_CASES)
    results = {}
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=console, transient=True) as progress:
        task = progress.add_task("NESC check cases", total=len(cases))
        for n in cases:
            progress.update(task, description=f"NESC case {n:2d}")
            results[n] = verify_case(n, out)
            progress.advance(task)
    n_fail = n_info = 0
    for n, comps in results.items():
        table = Table(title=f"NESC case {n:02d}: largest deviation from the NASA tools' median over 30 s",
                      title_justify="left")
        for col, just in (("variable", "left"), ("rlvsim", "right"), ("worst NASA tool", "right"),
                          ("tool", "center"), ("tools", "right"), ("", "center")):
            table.add_column(col, justify=just)
        for c in comps:
            asserted = c.variable in ASSERTED_VARIABLES
            if c.passed:
                ok = "[green]ok[/]"
            else:
                ok = "[red]OUTSIDE[/]" if asserted else "[yellow]outside (info)[/]"
            n_fail += asserted and not c.passed
            n_info += (not asserted) and not c.passed
            table.add_row(c.variable, _fmt(c.ours_max_dev), _fmt(c.worst_tool_max_dev), c.worst_tool,
                          str(c.n_tools), ok)
        console.print(table)
    console.print(f"wrote {len(results)} CSV file(s) to {out}")
    if n_info:
        console.print(f"[yellow]{n_info} informational variable(s) (not in the verified set) outside the spread[/]")
    if n_fail:
        console.print(f"[red]{n_fail} variable(s) outside the NASA tools' spread[/]")
        raise typer.Exit(1)
    console.print(f"[green]all verified variables ({len(ASSERTED_VARIABLES)} per case, where the NASA data has them) "
                  "inside the NASA tools' spread[/]")


@campaign_app.command("run")
def campaign_run(
    file: str = typer.Argument(..., help="Campaign file: a TOML path or a shipped name (see `rlvsim list`)."),
    store: Path = typer.Option(..., "--store", help="Zarr store to create, or to resume."),
    runs: Optional[int] = typer.Option(None, "--runs", help="Number of runs (overrides the file's)."),
    workers: Optional[int] = typer.Option(None, "--workers",
                                          help="Local Dask worker processes (default: CPU count; 0: in this process)."),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="Runs per vmapped chunk (default: the file's)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of an existing Dask scheduler."),
    metrics_only: bool = typer.Option(False, "--metrics-only", help="Store no histories, whatever the file says."),
):
    """Run a dispersion campaign into a Zarr store; rerun the same command to resume it."""
    from rlvsim.campaign.execute import run_campaign
    from rlvsim.campaign.spec import load_campaign

    try:
        campaign = load_campaign(file, runs=runs, metrics_only=metrics_only)
        console.print(f"campaign {campaign.name}: {campaign.runs} runs x {len(campaign.controllers)} controller(s) "
                      f"of {campaign.scenario.name}, {len(campaign.draws)} draws per run")
        summary = run_campaign(campaign, store, workers=workers, chunk_size=chunk_size, scheduler=scheduler)
    except InputError as exc:
        _fail(exc)
    total = summary.runs * len(summary.controllers)
    console.print(f"{summary.chunks_computed} chunk(s) computed, {summary.chunks_skipped} already in the store, "
                  f"{summary.wall_s:.1f} s; {summary.completed}/{total} runs completed, "
                  f"{summary.successes}/{total} met the criteria; store: {summary.store}")


@campaign_app.command("replay")
def campaign_replay(
    store: Path = typer.Argument(..., help="Campaign store."),
    run: int = typer.Argument(..., help="Run index (0-based)."),
    controller: Optional[str] = typer.Option(None, "--controller", "-c", help="Controller (default: the first)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the run's time series to DIR as NetCDF."),
):
    """Rerun one run of a store alone and check that it reproduces the stored metrics exactly."""
    from rlvsim.campaign.replay import COMPARED, replay_dataset, replay_run

    try:
        rep = replay_run(store, run, controller)
    except InputError as exc:
        _fail(exc)
    table = Table(title=f"run {rep.run} ({rep.controller}): stored vs replayed", title_justify="left")
    for col in ("quantity", "stored", "replayed", ""):
        table.add_column(col)
    for k in COMPARED:
        if k in ("draw_value", "parameter_value"):
            continue
        a, b = np.atleast_1d(rep.stored[k]), np.atleast_1d(rep.replayed[k])
        same = np.array_equal(a, b, equal_nan=True)
        table.add_row(k, " ".join(f"{v:.10g}" for v in a), " ".join(f"{v:.10g}" for v in b),
                      "[green]identical[/]" if same else "[red]DIFFERENT[/]")
    console.print(table)
    same_draws = all(k not in rep.mismatches for k in ("draw_value", "parameter_value"))
    console.print(f"draws and applied parameters: {'identical' if same_draws else 'DIFFERENT'}")
    if out is not None:
        from rlvsim.campaign.store import CampaignStore

        out.mkdir(parents=True, exist_ok=True)
        name = CampaignStore.open(store).attrs["campaign"]
        path = output_path(out, str(name), f"run{rep.run}", rep.controller, suffix=".nc")
        replay_dataset(rep, name).to_netcdf(path, engine="netcdf4")
        console.print(f"wrote {path}")
    if not rep.identical:
        console.print(f"[red]replay differs from the store in: {', '.join(rep.mismatches)}[/]")
        raise typer.Exit(1)
    console.print("[green]the replay reproduces the stored run exactly[/]")


@campaign_app.command("report")
def campaign_report(
    store: Path = typer.Argument(..., help="Campaign store."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder (default: STORE_report)."),
):
    """Summary statistics, success rate, envelopes, histograms and worst runs (CSV, PNG, HTML)."""
    from rlvsim.analysis.campaign_report import write_campaign_report

    out = out if out is not None else store.with_name(store.name + "_report")
    try:
        paths = write_campaign_report(store, out)
    except InputError as exc:
        _fail(exc)
    import pandas as pd

    success = pd.read_csv(paths["success"])
    for row in success.itertuples(index=False):
        console.print(f"{row.controller}: {row.successes}/{row.runs} runs met the criteria "
                      f"({100 * row.success_rate:.1f} %, 95 % interval {100 * row.success_rate_low95:.1f}-"
                      f"{100 * row.success_rate_high95:.1f} %)")
    console.print(f"wrote {', '.join(p.name for p in paths.values())} to {out}")


@app.command("bench")
def bench_command(
    json_file: Optional[Path] = typer.Option(None, "--json", help="Write the report as JSON to FILE."),
    quick: bool = typer.Option(False, "--quick", help="Small, short workloads (a smoke test)."),
    only: Optional[list[str]] = typer.Option(None, "--only", help="Run only this workload (repeatable)."),
):
    """Benchmarks: plant, closed loop warm and cold, campaign throughput, peers (JSBSim, NumPy, SciPy)."""
    import sys

    root = Path(__file__).resolve().parents[2]
    if not (root / "benchmarks" / "harness.py").is_file():
        _fail("rlvsim bench: the benchmarks/ folder of the rlvsim repository is needed; run it from a "
              "source checkout (pip install -e \".[bench]\")")
    sys.path.insert(0, str(root))
    from benchmarks.harness import WORKLOAD_NAMES, main as bench_main

    bad = [w for w in (only or []) if w not in WORKLOAD_NAMES]
    if bad:
        _fail(f"--only: unknown workload {bad[0]!r}; allowed: {', '.join(WORKLOAD_NAMES)}")
    report = bench_main(None if json_file is None else str(json_file), quick, only or None, console=console)
    if any("error" in r for r in report["workloads"]):
        raise typer.Exit(1)


def main():  # pragma: no cover
    app()

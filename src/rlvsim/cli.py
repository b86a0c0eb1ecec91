"""The ``rlvsim`` command line."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Literal, NoReturn

import numpy as np
import typer
from rich.console import Console, JustifyMethod
from rich.table import Table
from typer.core import TyperGroup

from rlvsim.config import InputError, output_path


def _error_lines(exc: InputError) -> list[str]:
    return [f"error: {line}" for line in exc.lines()]


def _click_signals() -> tuple[type[BaseException], ...]:
    """The exceptions that belong to the command-line framework and pass through as they
    are: ``typer.Exit``/``Abort`` and click's ``ClickException`` (``UsageError``,
    ``NoSuchOption``, ``BadParameter``: usage errors, exit status 2). A recent Typer carries
    its own copy of click (``typer._click``), whose classes are not the standalone click's:
    they are taken from ``typer.BadParameter``'s bases, and click's as well (an older Typer)."""
    kinds: list[type[BaseException]] = [typer.Exit, typer.Abort]
    kinds += [c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"]
    try:
        import click
    except ImportError:  # Typer's own click only
        pass
    else:
        kinds += [click.ClickException, click.exceptions.Exit, click.Abort]
    return tuple(dict.fromkeys(kinds))


_PASS_THROUGH = _click_signals()


class _Guarded(TyperGroup):
    """The top-level command: a refused input prints ``error: FILE: field: ...`` lines and
    exits with status 2; a usage error (an unknown option, a bad value) is click's usage
    message with status 2; any other exception prints one line and exits with 1 (with
    ``--debug``: the traceback)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except _PASS_THROUGH:
            raise
        except InputError as exc:
            for line in _error_lines(exc):
                err_console.print(line, highlight=False, markup=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except Exception as exc:  # an internal error, not the user's input
            if ctx.params.get("debug"):
                raise
            text = " ".join(str(exc).split())[:300]
            err_console.print(
                f"error: internal error: {type(exc).__name__}: {text}; rerun with --debug for the "
                "traceback, and please report it",
                highlight=False,
                markup=False,
                soft_wrap=True,
            )
            raise typer.Exit(1) from None


app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    cls=_Guarded,
    pretty_exceptions_show_locals=False,
    help="rlvsim: reentry RLV attitude control, verified 6-DoF simulation.",
)
verify_app = typer.Typer(no_args_is_help=True, help="Verify the simulator against reference data.")
app.add_typer(verify_app, name="verify")
campaign_app = typer.Typer(no_args_is_help=True, help="Dispersion campaigns: run, replay a run, report.")
app.add_typer(campaign_app, name="campaign")
daveml_app = typer.Typer(no_args_is_help=True, help="DAVE-ML (AIAA S-119) model files.")
app.add_typer(daveml_app, name="daveml")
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
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
):
    """rlvsim: reentry RLV attitude control, verified 6-DoF simulation."""
    from rlvsim._cache import enable_compilation_cache

    enable_compilation_cache()  # compiled programs persist across commands ($RLVSIM_CACHE_DIR)


def _fail(message: str | InputError, code: int = 2) -> NoReturn:
    """Print ``error: ...`` (one line per problem; messages may hold [sections]) and exit."""
    lines = _error_lines(message) if isinstance(message, InputError) else [f"error: {message}"]
    for line in lines:
        err_console.print(line, highlight=False, markup=False, soft_wrap=True)
    raise typer.Exit(code)


@app.command("run")
def run_command(
    scenario: str = typer.Argument(..., help="Scenario: a TOML path or a shipped name (see `rlvsim list`)."),
    controller: str = typer.Option(
        "cafhc",
        "--controller",
        "-c",
        help="Controller: a registered name (`rlvsim list`), path/to/file.py:ClassName, "
        "or none (open loop, the scenario's schedule).",
    ),
    controller_params: Path | None = typer.Option(
        None,
        "--controller-params",
        help="TOML file with the controller's parameters, instead of the scenario's controllers.NAME table.",
    ),
    precision: str | None = typer.Option(
        None,
        "--precision",
        help="The flight's arithmetic: float64 or float32 (default: the scenario's; docs/precision.md).",
    ),
    out: Path = typer.Option(Path("results"), "--out", "-o", help="Output folder."),
):
    """Simulate a scenario; write OUT/<scenario>_<controller>.nc and, closed loop, its plot (.png)."""
    from rlvsim.scenario import load_scenario
    from rlvsim.sim.run import simulate

    try:
        sc = load_scenario(scenario)
        if precision is not None:
            sc = sc.with_precision(precision)
        if controller != "none" and not sc.has_reference and sc.spec.open_loop is not None:
            controller = "none"
        with console.status(f"simulating {sc.name} with {controller} ..."):
            result = simulate(sc, controller, params=controller_params)
    except InputError as exc:
        _fail(exc)
    controller = result.controller
    path = result.to_netcdf(output_path(out, sc.name, controller, suffix=".nc"))
    if controller != "none":
        fig = result.plot()
        fig.savefig(output_path(out, sc.name, controller, suffix=".png"), dpi=120)
    style = "green" if result.completed else "yellow"
    when = "" if result.completed else f" at t = {result.t_fail:.4f} s"
    console.print(f"[{style}]{result.status.description}{when}[/]; wrote {path}")
    if not result.completed:
        raise typer.Exit(1)


def _progress_bar():
    """The commands' progress bar: the item in progress, a bar, done/total, time elapsed."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )


def _with_progress(total: int, work):
    """Run ``work(step)`` under a progress bar of ``total`` steps; ``work`` calls
    ``step(label)`` as it starts each item, and the bar names the item in progress."""
    with _progress_bar() as progress:
        task = progress.add_task("simulating", total=total)
        started: list[str] = []

        def step(label: str):
            if started:
                progress.advance(task)
            started.append(label)
            progress.update(task, description=label, refresh=True)

        try:
            done = work(step)
        except InputError as exc:
            _fail(exc)
        progress.advance(task)
    return done


@app.command("reproduce")
def reproduce_command(
    out: Path = typer.Option(Path("results/paper"), "--out", "-o", help="Output folder."),
    beyond: bool = typer.Option(
        True, "--beyond/--paper-only", help="Also fly the scenarios beyond the paper (the report's last section)."
    ),
):
    """Reproduce the paper: both flight cases with CAFHC and AFHC, Figures 3-8, metrics, report;
    then the scenarios beyond the paper that make CAFHC's compound parts act."""
    from rlvsim.analysis.reproduce import BEYOND_THE_PAPER, CONTROLLERS, PAPER_CASES, reproduce

    n_runs = len(CONTROLLERS) * (len(PAPER_CASES) + (len(BEYOND_THE_PAPER) if beyond else 0))
    done = _with_progress(n_runs + 1, lambda step: reproduce(out, progress=step, beyond=beyond))
    console.print(_summary_table(done["table"], "The paper's cases (errors after 2 s; deflections as commanded)"))
    if done["comparison"]:
        cmp = Table(title="Beyond the paper: CAFHC against AFHC", title_justify="left")
        for col in ("scenario", "CAFHC rms", "AFHC rms", "max tau", "verdict"):
            cmp.add_column(col, overflow="fold")
        for r in done["comparison"]:
            cmp.add_row(
                r["scenario"],
                f"{r['cafhc_rms_sum_deg']:.3g}",
                f"{r['afhc_rms_sum_deg']:.3g}",
                f"{r['tau_max']:.2g}",
                r["verdict"],
            )
        console.print(cmp)
    claims = Table(title="The paper's claims", title_justify="left")
    for col in ("claim", "rlvsim", "verdict"):
        claims.add_column(col, overflow="fold")
    for r in done["claims"]:
        claims.add_row(r["claim"], r["rlvsim"], r["verdict"])
    console.print(claims)
    console.print(
        f"wrote {len(done['figures'])} figure files, {done['metrics_csv'].name}, {done['metrics_md'].name} "
        f"and {done['report']} in {out}"
    )


def _summary_table(table, title: str) -> Table:
    """A compact rich table of a metrics DataFrame: one row per case, controller and channel."""
    t = Table(title=title, title_justify="left")
    for col in ("case", "ctrl", "channel", "max err", "rms err", "max cmd", "beyond limit (s)"):
        t.add_column(col, justify="left" if col in ("case", "ctrl", "channel") else "right", overflow="fold")
    for r in table.itertuples(index=False):
        t.add_row(
            r.case,
            r.controller.upper(),
            r.channel,
            f"{r.max_abs_error_deg:.3g}",
            f"{r.rms_error_deg:.3g}",
            f"{r.max_abs_deflection_command_deg:.3g}",
            f"{r.time_command_beyond_limit_s:.3g}",
        )
    return t


def _controller_params_option(values: list[str] | None, names: list[str]) -> dict[str, Path]:
    """``--controller-params NAME=FILE`` (repeatable) -> {NAME: FILE}; NAME one of
    ``names`` (the controllers as given in --controllers), FILE an existing file. A
    malformed value is a usage error (exit status 2) naming the option and what it allows."""
    out: dict[str, Path] = {}
    allowed = ", ".join(names)
    for value in values or ():
        # NAME may be path/to/file.py:ClassName: split at the '=' whose left part is a controller
        splits = [(value[:i], value[i + 1 :]) for i, ch in enumerate(value) if ch == "="]
        if not splits:
            raise typer.BadParameter(
                f"{value!r} is not NAME=FILE; NAME one of the --controllers ({allowed}), "
                "FILE a TOML file of that controller's parameters",
                param_hint="'--controller-params'",
            )
        name, file = next(((n, f) for n, f in splits if n.strip() in names), splits[0])
        name, file = name.strip(), file.strip()
        if name not in names:
            raise typer.BadParameter(
                f"{value!r}: {name!r} is not one of the --controllers; allowed: {allowed}",
                param_hint="'--controller-params'",
            )
        if name in out:
            raise typer.BadParameter(
                f"{value!r}: {name!r} is given twice; one file per controller", param_hint="'--controller-params'"
            )
        path = Path(file)
        if not path.is_file():
            raise typer.BadParameter(
                f"{value!r}: no file {file!r}; FILE: a TOML file of {name}'s parameters",
                param_hint="'--controller-params'",
            )
        out[name] = path
    return out


@app.command("compare")
def compare_command(
    scenarios: list[str] = typer.Argument(..., help="Scenarios: shipped names or TOML paths."),
    controllers: str = typer.Option(
        "cafhc,afhc",
        "--controllers",
        "-c",
        help="Comma-separated controllers: registered names or path/to/file.py:ClassName.",
    ),
    controller_params: list[str] | None = typer.Option(
        None,
        "--controller-params",
        metavar="NAME=FILE",
        help="A controller's parameters from a TOML file, instead of the scenarios' controllers.NAME table: "
        "NAME as given in --controllers. Repeatable, once per controller. NAME@TAG in --controllers "
        "flies NAME with the file given for NAME@TAG, beside NAME's own parameters.",
    ),
    out: Path = typer.Option(Path("results/compare"), "--out", "-o", help="Output folder."),
    t_start: float = typer.Option(2.0, "--t-start", help="Start of the metrics window (s)."),
    precision: str | None = typer.Option(
        None,
        "--precision",
        help="The runs' arithmetic: float64 or float32 (default: each scenario's; docs/precision.md).",
    ),
):
    """Fly every scenario with every controller; standard metrics, overlay figures, report."""
    from rlvsim.analysis.compare import compare

    names = [c.strip() for c in controllers.split(",") if c.strip()]
    if not names:
        _fail("--controllers: give one or more controllers, comma-separated")
    params = _controller_params_option(controller_params, names)
    arithmetic = {} if precision is None else {"precision": precision}  # absent: each scenario's
    done = _with_progress(
        len(scenarios) * len(names) + 1,
        lambda step: compare(scenarios, names, out=out, t_start=t_start, progress=step, params=params, **arithmetic),
    )
    from rich import box

    m = done.metrics
    cols = (
        ("controller", "ctrl"),
        ("channel", "ch"),
        ("iae", "IAE"),
        ("max_abs_error", "max"),
        ("rms_error", "rms"),
        ("settling_time", "t_s"),
        ("overshoot", "OS%"),
        ("total_variation", "TV"),
        ("time_at_limit", "t_lim"),
    )
    flown_in = m.attrs.get("precision", {})  # scenario -> the arithmetic it was flown in
    for scenario in dict.fromkeys(m["scenario"]):
        table = Table(
            title=f"{scenario}: errors (deg, deg s) after {t_start:g} s, settling (s), overshoot (%), "
            "commanded-deflection variation (deg), time at limit (s)"
            + (f"; flown in {flown_in[scenario]}" if scenario in flown_in else ""),
            title_justify="left",
            box=box.SIMPLE,
            padding=(0, 1),
        )
        for key, head in cols:
            table.add_column(head, justify="left" if key in ("controller", "channel") else "right", no_wrap=True)
        for r in m[m["scenario"] == scenario].itertuples(index=False):
            row = []
            for key, _ in cols:
                v = getattr(r, key)
                row.append(v if isinstance(v, str) else ("n/a" if not np.isfinite(v) else f"{v:.3g}"))
            table.add_row(*row)
        console.print(table)
    console.print(f"wrote {len(done.files)} files (runs, metrics.csv, metrics.md, figures, report.html) in {out}")


@app.command("evaluate")
def evaluate_cmd(
    suite: str = typer.Option("reentry-v1", "--suite", help="Suite file: a TOML path or a shipped name."),
    controllers: str = typer.Option(
        ..., "--controllers", help="Comma-separated controllers: names (rlvsim list) or path/to/file.py:Class."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the stores, the scorecard and the report."),
    runs: int | None = typer.Option(None, "--runs", help="Runs of every entry (overrides the suite's)."),
    workers: int | None = typer.Option(
        0, "--workers", help="Local Dask worker processes (0: in this process; default 0)."
    ),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Address of an existing Dask scheduler."),
    ablation: bool = typer.Option(
        True, "--ablation/--no-ablation", help="Rerun each realistic case with one component switched off at a time."
    ),
    ablation_runs: int | None = typer.Option(
        None, "--ablation-runs", help="Runs of each ablation (default: the case's)."
    ),
    controller_params: list[str] | None = typer.Option(
        None,
        "--controller-params",
        help="NAME=FILE: also fly NAME with the parameters of FILE (a tuned section), "
        "beside its shipped ones, as NAME@<FILE's stem>; repeatable.",
    ),
    precision: str | None = typer.Option(
        None,
        "--precision",
        help="The runs' arithmetic: float64 or float32 (overrides suite.precision; docs/precision.md).",
    ),
):
    """Fly controllers through a suite of realistic, dispersed cases; write the scorecard, ranking and report."""
    from rlvsim.analysis.scorecard import scorecard, write_scorecard
    from rlvsim.campaign.evaluate import evaluate
    from rlvsim.campaign.suite import load_suite

    names = [c.strip() for c in controllers.split(",") if c.strip()]
    params = {}
    for item in controller_params or []:
        name, sep, file = item.partition("=")
        if not sep or not name or not file:
            _fail(f"--controller-params: {item!r}; allowed: NAME=FILE (e.g. ndi=tuned/ndi.toml)")
        params[name.strip()] = file.strip()
    try:
        s = load_suite(suite, runs=runs, precision=precision)
        ev = evaluate(
            s,
            names,
            out,
            workers=workers,
            scheduler=scheduler,
            ablation=ablation,
            ablation_runs=ablation_runs,
            controller_params=params,
        )
        card = scorecard(s, ev)
        paths = write_scorecard(card, out, s.name, ev)
    except InputError as exc:
        _fail(exc)
    table = Table(title=f"{s.name}: ranking", title_justify="left")
    for col in card.ranking.columns:
        table.add_column(str(col))
    for _, r in card.ranking.iterrows():
        table.add_row(*(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r.values))
    console.print(table)
    console.print(
        f"{ev.runs} runs in {ev.wall_s:.0f} s, flown in {ev.precision}; "
        f"wrote {paths['scorecard_md']}, {paths['report']}"
    )


@app.command("tune")
def tune_command(
    scenarios: list[str] = typer.Argument(..., help="Scenarios to tune on: shipped names or TOML paths."),
    controller: str = typer.Option(
        ..., "--controller", "-c", help="The controller: a registered name or path/to/file.py:ClassName."
    ),
    params: str | None = typer.Option(
        None, "--params", help="Comma-separated tunable fields to tune (default: every one; docs/tuning.md)."
    ),
    runs: int = typer.Option(4, "--runs", help="Dispersed runs per scenario that tuning flies (campaign runs 0..N-1)."),
    heldout: int = typer.Option(16, "--heldout", help="Held-out runs per scenario that judge the result (runs N..)."),
    heldout_first: int | None = typer.Option(
        None,
        "--heldout-first",
        help="The first held-out run (default: --runs, the first run tuning did not fly); a rerun in the same "
        "folder may change it and --heldout: it judges the same tuning on other runs.",
    ),
    iterations: int = typer.Option(30, "--iterations", help="Budget of simulations of every method."),
    method: str = typer.Option(
        "adam", "--method", help="The method whose result is written: adam, lbfgs, slsqp, nelder-mead."
    ),
    references: bool = typer.Option(
        True, "--references/--no-references", help="Also run the other methods at the same budget, for comparison."
    ),
    dispersion: str | None = typer.Option(
        None,
        "--dispersion",
        help="Campaign file or name whose dispersion and fault tables disperse the runs "
        "(default: the shipped case2_dispersed).",
    ),
    t_start: float = typer.Option(2.0, "--t-start", help="Start of the cost's metrics window (s)."),
    reduction: str = typer.Option("mean", "--reduction", help="The runs' costs reduced by: mean or softmax."),
    seed: int = typer.Option(20261224, "--seed", help="Seed of the dispersed runs' draws."),
    gradient: str = typer.Option(
        "auto",
        "--gradient",
        help="The gradient: forward (mode), reverse (mode, checkpointed), or auto: forward up to 16 "
        "coordinates, reverse above (docs/tuning.md).",
    ),
    out: Path = typer.Option(Path("results/tune"), "--out", "-o", help="Output folder (rerun to resume)."),
):
    """Tune a controller's gains by gradient through the closed loop; judge them on held-out runs."""
    from rlvsim.tune.run import tune

    fields = [p.strip() for p in params.split(",") if p.strip()] if params else None
    with _progress_bar() as bar:
        task = bar.add_task("preparing (compiling the flight and its gradient) ...", total=None)

        def progress(label: str, done: int, total: int) -> None:
            bar.update(task, description=label, completed=done, total=total, refresh=True)

        try:
            result = tune(
                scenarios,
                controller,
                out,
                params=fields,
                method=method,
                iterations=iterations,
                runs=runs,
                heldout=heldout,
                heldout_first=heldout_first,
                dispersion=dispersion,
                seed=seed,
                metrics_start=t_start,
                reduction=reduction,
                references=references,
                gradient=gradient,
                progress=progress,
                command="rlvsim " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
            )
        except InputError as exc:
            _fail(exc)
    table = Table(title=f"{result.problem.name}: best cost after {iterations} simulations", title_justify="left")
    for col in ("method", "simulations", "gradients", "wall (s)", "first cost", "best cost"):
        table.add_column(col)
    for m, st in result.states.items():
        h = st.history
        table.add_row(
            m,
            str(len(h)),
            str(int(sum(r["gradient"] for r in h))),
            f"{h[-1]['wall_s']:.1f}" if h else "-",
            f"{h[0]['cost']:.4g}" if h else "-",
            f"{st.best_cost:.4g}",
        )
    console.print(table)
    t = result.timing
    console.print(
        f"gradient in {t['gradient_mode']} mode over {t['coordinates']} coordinates; its first call (tracing and "
        f"compilation) took {t['gradient_first_call_s']:.1f} s, the cost's {t['cost_first_call_s']:.1f} s, "
        "before the methods' clocks"
    )
    mean = result.heldout.groupby("gains")["cost"].mean()
    console.print(
        f"held-out cost (mean of {heldout} runs per scenario): shipped {mean['shipped']:.4g}, tuned {mean['tuned']:.4g}"
    )
    console.print(
        f"wrote {len(result.files)} files in {out}, the tuned section in {out / (result.problem.name + '.toml')}"
    )


@app.command("descent-report")
def descent_report_command(
    runs: list[Path] = typer.Argument(
        ...,
        help="Runs of one scenario: NetCDF files written by `rlvsim run` or "
        "`rlvsim compare` (<scenario>_<controller>.nc).",
    ),
    out: Path = typer.Option(Path("results/descent"), "--out", "-o", help="Output folder."),
):
    """Dynamic pressure, control effectiveness (the attitude model's g) and tracking errors along runs:
    a figure, a table and report.html."""
    import xarray as xr

    from rlvsim.analysis.descent import descent_report

    datasets = {}
    for path in runs:
        if not path.is_file():
            _fail(f"{path}: no such file; allowed: a NetCDF run of `rlvsim run` or `rlvsim compare`")
        try:
            ds = xr.load_dataset(path)
        except Exception as exc:  # noqa: BLE001  (any reader error: not a run file)
            _fail(f"{path}: not a NetCDF run ({exc})")
        name = str(ds.attrs.get("controller", path.stem))
        if name in datasets:
            _fail(f"{path}: a second run of controller {name!r}; allowed: one run per controller")
        datasets[name] = ds
    try:
        done = descent_report(datasets, out)
    except (ValueError, KeyError) as exc:
        _fail(str(exc))
    t = done["table"]
    table = Table(
        title="Along the runs: errors (deg) over the whole run, effectiveness g_ii (rad/s2 per rad), "
        "dynamic pressure (kPa)",
        title_justify="left",
    )
    for col in ("ctrl", "status", "t_end", "channel", "rms err", "max err", "g min", "g max", "qbar 0", "qbar end"):
        table.add_column(col, overflow="fold")
    for r in t.itertuples(index=False):
        table.add_row(
            r.controller,
            r.status,
            _fmt(r.t_end_s),
            r.channel,
            _fmt(r.rms_error_deg),
            _fmt(r.max_abs_error_deg),
            _fmt(r.g_min_per_s2),
            _fmt(r.g_max_per_s2),
            _fmt(r.qbar_start_kPa),
            _fmt(r.qbar_end_kPa),
        )
    console.print(table)
    console.print(f"wrote {', '.join(p.name for p in done['files'])} in {out}")


@app.command("trim")
def trim_command(
    scenario: str = typer.Argument(..., help="Scenario: a TOML path or a shipped name (see `rlvsim list`)."),
    mode: str = typer.Option(
        "moments",
        "--mode",
        help="moments (p, q, r-dot), forces (+ alpha, beta-dot), "
        "full (+ V-dot) or longitudinal (V, alpha, q-dot; wings level, as NASA's NESC "
        "F-16 trim); docs/trim.md.",
    ),
    turn_rate: float = typer.Option(0.0, "--turn-rate", help="Steady turn rate, deg/s (positive right)."),
    gamma: str | None = typer.Option(
        None,
        "--gamma",
        help="Flight-path angle in deg, or 'free' (modes full, "
        "longitudinal); default 0, free there on a vehicle without throttle.",
    ),
    throttle: float | None = typer.Option(
        None,
        "--throttle",
        help="Throttle 0..1 (a vehicle with propulsion): held there; default 0, free in modes full and longitudinal.",
    ),
    alpha: float | None = typer.Option(
        None,
        "--alpha",
        help="Angle of attack, deg (fixed in mode moments, the initial guess otherwise); default the scenario's.",
    ),
    altitude: float | None = typer.Option(None, "--altitude", help="Altitude, m; default the scenario's."),
    mach: float | None = typer.Option(None, "--mach", help="Mach number; default the scenario's airspeed."),
    modes: bool = typer.Option(False, "--modes", help="Also linearise there and list the modes."),
    json_file: Path | None = typer.Option(None, "--json", help="Write the trim point as JSON to FILE."),
):
    """Trim a scenario: the deflections (and angles) that zero the chosen derivatives."""
    import json
    import math

    from rlvsim.sim.trim import TrimError, trim
    from rlvsim.sim.trim_tables import modes_table, residual_table, trim_table

    gamma_rad: float | Literal["free"] | None
    if gamma is None:
        gamma_rad = None
    elif gamma == "free":
        gamma_rad = "free"
    else:
        try:
            gamma_rad = math.radians(float(gamma))
        except ValueError:
            _fail(f"--gamma: {gamma!r} is not a number of degrees; allowed: a number, or 'free'")
    try:
        point = trim(
            scenario,
            mode=mode,
            turn_rate=math.radians(turn_rate),
            gamma=gamma_rad,
            alpha=None if alpha is None else math.radians(alpha),
            altitude=altitude,
            mach=mach,
            throttle=throttle,
        )
        linear = None
        if modes:
            from rlvsim.sim.linearize import linearize

            linear = linearize(scenario, at=point)
    except (InputError, TrimError) as exc:
        _fail(str(exc))
    console.print(trim_table(point))
    console.print(residual_table(point))
    if linear is not None:
        console.print(modes_table(linear))
    if json_file is not None:
        data = point.to_dict()
        if linear is not None:
            data["modes"] = [
                {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}
                for row in linear.modes_table().to_dict(orient="records")
            ]  # strict JSON: no NaN, inf
        json_file.write_text(json.dumps(data, indent=2, default=str))
        console.print(f"wrote {json_file}")


@app.command("list")
def list_command():
    """List the shipped vehicles, scenarios, controllers, NESC check cases, campaigns, suites and
    non-ideal components."""
    from rlvsim.scenario import shipped_scenarios
    from rlvsim.vehicle import available_vehicles

    console.print("[bold]vehicles:[/] " + ", ".join(available_vehicles()))
    console.print("[bold]scenarios:[/] " + ", ".join(shipped_scenarios()))
    from rlvsim.control.registry import controller_names

    console.print("[bold]controllers:[/] " + ", ".join(controller_names()) + " (or path/to/file.py:ClassName)")
    console.print(
        "[bold]NESC check cases:[/] nesc_case_01 .. nesc_case_10, F-16: nesc_case_11, 12, 13p1 .. 13p4, "
        "15, 16 (`rlvsim verify nesc`)"
    )
    from rlvsim.campaign.spec import shipped_campaigns

    console.print("[bold]campaigns:[/] " + ", ".join(shipped_campaigns()))
    from rlvsim.campaign.suite import shipped_suites
    from rlvsim.realism import components

    console.print("[bold]suites:[/] " + ", ".join(shipped_suites()) + " (`rlvsim evaluate`)")
    console.print("[bold]non-ideal components:[/] " + ", ".join(components()) + " (a scenario's realism.<name>)")


def _fmt(x: float) -> str:
    return f"{x:.3g}"


@verify_app.command("nesc")
def verify_nesc(
    case: str | None = typer.Option(
        None, "--case", help="One check case: 1..10, 11, 12, 13p1..13p4, 15, 16 (default: all)."
    ),
    out: Path = typer.Option(Path("results/nesc"), "--out", "-o", help="Folder for nesc_case_NN.csv."),
    rates: str = typer.Option(
        "air_mass",
        "--rates",
        help="Body rates fed to the aerodynamic model (the scenario setting simulation.aerodynamic_rates): "
        "'air_mass' (relative to the air mass, the default, as NASA's tools 04 and 05 "
        "do) or 'ned' (relative to local NED).",
    ),
):
    """Fly NASA's NESC atmospheric check cases 1-16 and compare with the NASA tools."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from rlvsim.verify.nesc import (
        ASSERTED_VARIABLES,
        RATE_CONVENTIONS,
        SIDES_WITH,
        run_case,
        sides_with,
        write_case_csv,
    )
    from rlvsim.verify.reference import ALL_CASES, case_id, case_key, compare_to_reference, reference_times

    if rates not in RATE_CONVENTIONS:
        _fail(f"--rates: {rates!r}; allowed: {', '.join(RATE_CONVENTIONS)}")
    cases: list[int | str] = list(ALL_CASES)
    if case is not None:
        try:
            cases = [case_id(case)]
        except ValueError:
            _fail(f"--case: {case} is not an NESC check case; allowed: 1..10, 11, 12, 13p1, 13p2, 13p3, 13p4, 15, 16")
    results, frames = {}, {}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as progress:
        task = progress.add_task("NESC check cases", total=len(cases))
        for n in cases:
            progress.update(task, description=f"NESC case {case_key(n)}")
            frame = run_case(n, rates)
            write_case_csv(frame, n, out)
            results[n] = compare_to_reference(n, frame)
            frames[n] = frame
            progress.advance(task)
    n_fail = n_info = n_sided = 0
    for n, comps in results.items():
        table = Table(
            title=f"NESC case {case_key(n)}: largest deviation from the NASA tools' median over "
            f"{reference_times(n)[-1]:g} s",
            title_justify="left",
        )
        columns: tuple[tuple[str, JustifyMethod], ...] = (
            ("variable", "left"),
            ("rlvsim", "right"),
            ("worst NASA tool", "right"),
            ("tool", "center"),
            ("tools", "right"),
            ("", "center"),
        )
        for col, just in columns:
            table.add_column(col, justify=just)
        for c in comps:
            asserted = c.variable in ASSERTED_VARIABLES
            sided = None
            if not c.passed and (case_key(n), c.variable) in SIDES_WITH:
                tool = SIDES_WITH[case_key(n), c.variable][0]
                mine, others = sides_with(n, frames[n], c.variable, tool)
                sided = tool if mine < others else None
            if c.passed:
                ok = "[green]ok[/]"
            elif sided is not None:
                ok = f"[cyan]sides with {sided}[/]"
                n_sided += 1
            else:
                ok = "[red]OUTSIDE[/]" if asserted else "[yellow]outside (info)[/]"
            n_fail += asserted and not c.passed and sided is None
            n_info += (not asserted) and not c.passed
            table.add_row(
                c.variable, _fmt(c.ours_max_dev), _fmt(c.worst_tool_max_dev), c.worst_tool, str(c.n_tools), ok
            )
        console.print(table)
    console.print(f"wrote {len(results)} CSV file(s) to {out}")
    if n_sided:
        console.print(
            f"[cyan]{n_sided} variable(s) side with one NASA tool, as docs/verification.md explains "
            "case by case (rlvsim nearer that tool than any other tool is)[/]"
        )
    if n_info:
        console.print(f"[yellow]{n_info} informational variable(s) (not in the verified set) outside the spread[/]")
    if n_fail:
        console.print(f"[red]{n_fail} variable(s) outside the NASA tools' spread[/]")
        raise typer.Exit(1)
    console.print(
        f"[green]all verified variables ({len(ASSERTED_VARIABLES)} per case, where the NASA data has them) "
        "inside the NASA tools' spread[/]"
    )


@campaign_app.command("run")
def campaign_run(
    file: str = typer.Argument(..., help="Campaign file: a TOML path or a shipped name (see `rlvsim list`)."),
    store: Path = typer.Option(..., "--store", help="Zarr store to create, or to resume."),
    runs: int | None = typer.Option(None, "--runs", help="Number of runs (overrides the file's)."),
    workers: int | None = typer.Option(
        None, "--workers", help="Local Dask worker processes (default: CPU count; 0: in this process)."
    ),
    chunk_size: int | None = typer.Option(None, "--chunk-size", help="Runs per vmapped chunk (default: the file's)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Address of an existing Dask scheduler."),
    metrics_only: bool = typer.Option(False, "--metrics-only", help="Store no histories, whatever the file says."),
    precision: str | None = typer.Option(
        None,
        "--precision",
        help="The runs' arithmetic: float64 or float32 (overrides campaign.precision; docs/precision.md).",
    ),
):
    """Run a dispersion campaign into a Zarr store; rerun the same command to resume it."""
    from rlvsim.campaign.execute import run_campaign
    from rlvsim.campaign.spec import load_campaign

    try:
        campaign = load_campaign(file, runs=runs, metrics_only=metrics_only, precision=precision)
        console.print(
            f"campaign {campaign.name}: {campaign.runs} runs x {len(campaign.controllers)} controller(s) "
            f"of {campaign.scenario.name}, {len(campaign.draws)} draws per run"
        )
        summary = run_campaign(campaign, store, workers=workers, chunk_size=chunk_size, scheduler=scheduler)
    except InputError as exc:
        _fail(exc)
    total = summary.runs * len(summary.controllers)
    if summary.repaired:
        console.print(
            f"[yellow]damaged chunk files found and recomputed: {', '.join(summary.repaired)}[/]", highlight=False
        )
    console.print(
        f"{summary.chunks_computed} chunk(s) computed, {summary.chunks_skipped} already in the store, "
        f"{summary.wall_s:.1f} s; {summary.completed}/{total} runs completed, "
        f"{summary.successes}/{total} met the criteria; store: {summary.store}"
    )


@campaign_app.command("replay")
def campaign_replay(
    store: Path = typer.Argument(..., help="Campaign store."),
    run: int = typer.Argument(..., help="Run index (0-based)."),
    controller: str | None = typer.Option(None, "--controller", "-c", help="Controller (default: the first)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the run's time series to DIR as NetCDF."),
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
        table.add_row(
            k,
            " ".join(f"{v:.10g}" for v in a),
            " ".join(f"{v:.10g}" for v in b),
            "[green]identical[/]" if same else "[red]DIFFERENT[/]",
        )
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
    out: Path | None = typer.Option(None, "--out", "-o", help="Output folder (default: STORE_report)."),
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
        console.print(
            f"{row.controller}: {row.successes}/{row.runs} runs met the criteria "
            f"({100 * row.success_rate:.1f} %, 95 % interval {100 * row.success_rate_low95:.1f}-"
            f"{100 * row.success_rate_high95:.1f} %)"
        )
    console.print(f"wrote {', '.join(p.name for p in paths.values())} to {out}")


@daveml_app.command("check")
def daveml_check(
    files: list[str] = typer.Argument(..., help="DAVE-ML files (paths, or shipped names such as HL20_aero)."),
):
    """Load each DAVE-ML file and run its own checkData static shots; a table of the results.

    Exit status 0: every file loads and every shot's outputs are within their tolerance;
    1: a shot fails; 2: a file is refused (one error line naming the file, line and element)."""
    from rlvsim.vehicle.daveml import check_shot, load_daveml, shipped_daveml
    from rlvsim.vehicle.daveml.model import SHIPPED

    table = Table(title="DAVE-ML checkData", title_justify="left")
    columns: tuple[tuple[str, JustifyMethod], ...] = (
        ("file", "left"),
        ("shots passed", "right"),
        ("outputs", "right"),
        ("worst error / tol", "right"),
        ("worst shot", "left"),
        ("", "center"),
    )
    for col, just in columns:
        table.add_column(col, justify=just, overflow="fold")
    refused = failed = 0
    for file in files:
        try:
            model = load_daveml(shipped_daveml(file) if file in SHIPPED and not Path(file).exists() else Path(file))
            results = [check_shot(model, shot) for shot in model.check_data]
        except InputError as exc:
            refused += 1
            for line in _error_lines(exc):
                err_console.print(line, highlight=False, markup=False, soft_wrap=True)
            table.add_row(file, "-", "-", "-", "-", "[red]REFUSED[/]")
            continue
        passed = sum(r.ok for r in results)
        worst = max(results, key=lambda r: r.worst_ratio(), default=None)
        n_out = sum(len(r.outputs) for r in results)
        ok = passed == len(results)
        failed += not ok
        status = "[green]ok[/]" if ok and results else ("[yellow]no checkData[/]" if ok else "[red]FAIL[/]")
        table.add_row(
            file,
            f"{passed}/{len(results)}",
            str(n_out),
            "-" if worst is None else f"{worst.worst_ratio():.3g}",
            "-" if worst is None else worst.shot,
            status,
        )
    console.print(table)
    if refused or failed:
        console.print(f"[red]{failed} file(s) with failing shots, {refused} refused[/]")
        raise typer.Exit(2 if refused else 1)
    console.print(f"[green]all {len(files)} file(s) load and pass their checkData[/]")


@app.command("bench")
def bench_command(
    json_file: Path | None = typer.Option(None, "--json", help="Write the report as JSON to FILE."),
    quick: bool = typer.Option(False, "--quick", help="Small, short workloads (a smoke test)."),
    only: list[str] | None = typer.Option(None, "--only", help="Run only this workload (repeatable)."),
    alongside: Path | None = typer.Option(
        None,
        "--alongside",
        help="A checkout of an older version, installed in DIR/.venv: campaign_alongside flies both side by side.",
    ),
    baseline: Path | None = typer.Option(
        None,
        "--baseline",
        help="Print every measure as a ratio to this earlier report "
        "(default: benchmarks/results/baseline.json if it exists).",
    ),
    record_baseline: bool = typer.Option(False, "--record-baseline", help="Write this report as the baseline."),
    gpu: bool = typer.Option(
        False,
        "--gpu",
        help="Instead: the GPU script (benchmarks/gpu.py): plant, CAFHC and PID batches of 1e3-1e5 in "
        "float64 and float32, batch sizes from the device's memory, within --budget-s.",
    ),
    dry_run: bool = typer.Option(False, "--dry-run", help="With --gpu: tiny batches on any device (a check)."),
    budget_s: float = typer.Option(300.0, "--budget-s", help="With --gpu: start no row past this many seconds."),
    expected: str | None = typer.Option(
        None, "--expected", help="With --gpu: the expected figures for this device (e.g. H100), not the one found."
    ),
):
    """Benchmarks: plant, closed loop warm and cold, campaign throughput (also against an older
    version alongside), peers (JSBSim, NumPy, SciPy); every measure against the last baseline."""
    import sys

    root = Path(__file__).resolve().parents[2]
    if not (root / "benchmarks" / "harness.py").is_file():
        _fail(
            "rlvsim bench: the benchmarks/ folder of the rlvsim repository is needed; run it from a "
            'source checkout (pip install -e ".[bench]")'
        )
    sys.path.insert(0, str(root))
    if gpu:
        if only or alongside or baseline or record_baseline or quick:
            _fail(
                "rlvsim bench --gpu: --only, --quick, --alongside, --baseline and --record-baseline "
                "are not options of it"
            )
        from benchmarks.gpu import DEVICE_PEAKS, device_peaks
        from benchmarks.gpu import main as gpu_main

        if expected is not None and device_peaks(expected) is None:
            _fail(f"--expected {expected!r}: known devices: {', '.join(p.name for p in DEVICE_PEAKS)}")

        gpu_report = gpu_main(
            None if json_file is None else str(json_file),
            dry_run=dry_run,
            budget_s=budget_s,
            expected=expected,
            console=console,
        )
        if any(r["status"] == "error" for r in gpu_report["rows"]):
            raise typer.Exit(1)
        return
    if dry_run or expected is not None:
        _fail("rlvsim bench: --dry-run and --expected are options of --gpu")
    from benchmarks.harness import WORKLOAD_NAMES
    from benchmarks.harness import main as bench_main

    bad = [w for w in (only or []) if w not in WORKLOAD_NAMES]
    if bad:
        _fail(f"--only: unknown workload {bad[0]!r}; allowed: {', '.join(WORKLOAD_NAMES)}")
    try:
        report = bench_main(
            None if json_file is None else str(json_file),
            quick,
            only or None,
            console=console,
            alongside=None if alongside is None else str(alongside),
            baseline=None if baseline is None else str(baseline),
            record_baseline=record_baseline,
        )
    except ValueError as e:
        _fail(f"rlvsim bench: {e}")
    if any("error" in r for r in report["workloads"]):
        raise typer.Exit(1)


def main():  # pragma: no cover
    app()

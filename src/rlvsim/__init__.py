"""rlvsim: attitude control of reusable launch vehicles during atmospheric reentry.

A verified rigid-body 6-DoF simulator in JAX (float64), the compound adaptive fuzzy
H-infinity controller (CAFHC) of Mao, Dou, Zong & Ding and its AFHC baseline, and
Monte Carlo campaigns. SI units and radians inside; degrees only at the edges.
"""

from __future__ import annotations

import importlib.metadata
from typing import TYPE_CHECKING, Any

import jax

jax.config.update("jax_enable_x64", True)  # type: ignore[no-untyped-call]  # jax's Config.update has no annotations

try:  # one source of the version: the package metadata (pyproject.toml's [project] version)
    __version__: str = importlib.metadata.version("rlvsim")
except importlib.metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
    __version__ = "0+unknown"

# public re-exports (for users' controllers), imported after x64 is switched on;
# the redundant aliases mark them as re-exports
from rlvsim._pytree import pytree_dataclass as pytree_dataclass  # noqa: E402
from rlvsim._pytree import static_field as static_field  # noqa: E402

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping, Sequence
    from pathlib import Path

    import pandas as pd

    from rlvsim.analysis.compare import Comparison
    from rlvsim.analysis.scorecard import Scorecard
    from rlvsim.scenario import Scenario
    from rlvsim.sim.closed_loop import ClosedLoop
    from rlvsim.sim.linearize import LinearModel
    from rlvsim.sim.result import SimulationResult
    from rlvsim.sim.trim import TrimPoint

    #: a controller's parameters: a dict of its section's keys, or a TOML file holding them
    Params = Mapping[str, Any] | str | Path


def simulate(
    scenario: Scenario | str | Path, controller: str | type = "cafhc", params: Params | None = None
) -> SimulationResult:
    """Fly a scenario (a path, a shipped name or a loaded ``Scenario``) with a controller
    (a registered name such as ``cafhc``, ``afhc``; ``path/to/file.py:ClassName``; a
    controller class, for one defined in a script or a notebook; or ``none``); ``params``:
    the controller's parameters (dict or TOML file) instead of the scenario's
    ``[controllers.<name>]``, every number with its unit as in a scenario file.
    Returns a ``SimulationResult``: its dataset over ``time`` (s) in degrees for angles,
    angle rates and deflections, SI otherwise, a ``units`` attribute on every variable;
    attitude relative to local NED (3-2-1 Euler), body rates in body axes
    (docs/frames.md). A run that diverges returns its ``status`` and ``t_fail``."""
    from rlvsim.sim.run import simulate as _simulate

    return _simulate(scenario, controller, params)


def prepare(
    scenario: Scenario | str | Path, controller: str | type = "cafhc", params: Params | None = None, **options: Any
) -> ClosedLoop:
    """The ``ClosedLoop`` of a scenario and a controller (``rlvsim.sim.prepare.prepare``):
    fly it with ``rlvsim.sim.closed_loop.run`` (traceable: ``jit``, ``vmap``, ``grad``), or
    sample by sample with ``reset`` and ``step``; ``rlvsim.sim.result.result_of`` makes
    the ``SimulationResult``. Inside the loop everything is SI and radians (``ClosedLoop``:
    the plant's state in the inertial frame, body rates in body axes)."""
    from rlvsim.sim.prepare import prepare as _prepare

    return _prepare(scenario, controller, params, **options)


def compare(
    scenarios: Sequence[Scenario | str | Path],
    controllers: Sequence[str],
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    t_start: float = 2.0,
    params: Mapping[str, Params] | None = None,
    return_runs: bool = False,
) -> pd.DataFrame | Comparison:
    """Fly every scenario with every controller; return the standard metrics as a pandas
    DataFrame (one row per scenario, controller and channel, ``attrs["units"]``). With
    ``out``, also write the runs, ``metrics.csv``/``metrics.md``, overlay figures and
    ``report.html`` there. The metrics are in degrees (errors, deflections), seconds
    (times) and degrees of total variation, each column's unit in ``attrs["units"]``
    (docs/metrics.md). ``t_start``: start of the metrics window (s); ``params``:
    controller -> its parameters (dict or TOML file). ``return_runs=True`` returns the whole
    ``Comparison`` instead: ``.metrics``, ``.runs`` (scenario -> controller -> the run's
    xarray Dataset) and ``.files`` (``rlvsim.analysis.compare``)."""
    from rlvsim.analysis.compare import compare as _compare

    done = _compare(scenarios, controllers, out=out, t_start=t_start, progress=progress, params=params)
    return done if return_runs else done.metrics


def trim(scenario: Scenario | str | Path, **options: Any) -> TrimPoint:
    """Trim a scenario (``rlvsim.sim.trim.trim``): returns a ``TrimPoint`` in SI and radians
    (``to_dict()`` in degrees): the flight condition, the surfaces' positions, the residual
    derivatives (rad/s^2, rad/s, m/s^2). ``options``: ``mode`` (``moments``, ``forces``,
    ``full``, ``longitudinal``), ``gamma`` (rad, or ``"free"``); docs/trim.md."""
    from rlvsim.sim.trim import trim as _trim

    return _trim(scenario, **options)


def linearize(scenario: Scenario | str | Path, at: TrimPoint | None = None, **trim_options: Any) -> LinearModel:
    """Linearise a scenario about a trim point (``rlvsim.sim.linearize.linearize``): returns a
    ``LinearModel`` (``.sys`` a ``control.StateSpace``, ``.modes``, ``.modes_table()``).
    The states, inputs and outputs are named, in SI and radians (airspeed m/s, angles rad,
    body rates rad/s in body axes, deflections rad); docs/trim.md."""
    from rlvsim.sim.linearize import linearize as _linearize

    return _linearize(scenario, at=at, **trim_options)


def evaluate(
    suite: str | Path,
    controllers: Iterable[str],
    out: str | Path,
    *,
    runs: int | None = None,
    controller_params: Mapping[str, str | Path] | None = None,
    workers: int | None = 0,
    scheduler: str | None = None,
    ablation: bool = True,
    ablation_runs: int | None = None,
    progress: bool = True,
) -> Scorecard:
    """Fly ``controllers`` (names or ``path/to/file.py:Class``) through a suite (a shipped
    name such as ``reentry-v1`` or a TOML path) into stores under ``out``, then write the
    scorecard, the ranking and ``report.html`` there (docs/evaluate.md). ``runs``: every
    entry's runs; ``controller_params``: ``{NAME: FILE}``, NAME also flown with FILE's
    parameters as ``NAME@<stem>``. Returns the ``Scorecard`` (``.cards``, ``.ranking``,
    ``.worst``, ``.explanation``, ``.sentences``): errors and deflections in degrees, times
    in seconds, as in the suite's criteria (docs/evaluate.md)."""
    from rlvsim.analysis.scorecard import scorecard, write_scorecard
    from rlvsim.campaign.evaluate import evaluate as _evaluate
    from rlvsim.campaign.suite import load_suite

    s = load_suite(suite, runs=runs)
    ev = _evaluate(
        s,
        list(controllers),
        out,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        ablation=ablation,
        ablation_runs=ablation_runs,
        controller_params=controller_params,
    )
    card = scorecard(s, ev)
    write_scorecard(card, out, s.name, ev)
    return card

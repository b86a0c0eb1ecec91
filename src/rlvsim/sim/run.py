"""Run a scenario: prepare the closed loop, run it, return the result (``rlvsim.simulate``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rlvsim.scenario import Scenario, load_scenario
from rlvsim.sim.closed_loop import run
from rlvsim.sim.prepare import (  # noqa: F401  (the run's set-up, re-exported)
    FALLBACK_MEMORY_BYTES,
    MAX_STEPS_PER_RUN,
    RECORDED_PER_SAMPLE,
    available_memory_bytes,
    check_history_memory,
    closed_loop_spec,
    controller_params,
    controller_section,
    open_loop_spec,
    prepare,
    schedule_of,
)
from rlvsim.sim.result import SimulationResult, record_diagnostics, result_of  # noqa: F401


def simulate(
    scenario: Scenario | str | Path,
    controller: str | type = "cafhc",
    params: Mapping[str, Any] | str | Path | None = None,
) -> SimulationResult:
    """Fly ``scenario`` with ``controller``: a registered name (``rlvsim list``), a
    ``path/to/file.py:ClassName``, a controller class, or ``none`` (open loop). ``params``: the controller's
    parameters as a dict or a TOML file, instead of the scenario's ``[controllers.<name>]``."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    loop = prepare(scenario, controller, params)
    check_history_memory(scenario, loop.spec)
    return result_of(loop, run(loop))


def simulate_open_loop(scenario: Scenario | str | Path) -> SimulationResult:
    """Fly a scenario with its scheduled (or zero) deflections and no controller."""
    return simulate(scenario, "none")

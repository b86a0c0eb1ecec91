"""Preparing a flight: a scenario and a controller in, a ``ClosedLoop`` out.

``prepare`` is the host-side half of the one closed loop (``rlvsim.sim.closed_loop``):
it validates the controller's parameters, builds the controller against a
``DesignContext``, trims the start where the controller asks (``trim_request``), sizes
the run (one check of the sample period against the step and the output interval) and
collects what the result needs (``RunMeta``). Every driver calls it: ``simulate``,
campaigns, the NESC runner, ``compare``.
"""

from __future__ import annotations

import inspect
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np

from rlvsim.config import InputError
from rlvsim.control.base import DesignContext
from rlvsim.control.open_loop import DeflectionSchedule, ScheduleParams, constant_schedule
from rlvsim.dynamics.rigid_body import evaluate, plant_input
from rlvsim.scenario import Scenario, load_scenario
from rlvsim.sim.closed_loop import ClosedLoop, LoopSpec, RunMeta
from rlvsim.sim.integrators import NAME as INTEGRATOR

#: values recorded per output sample, an upper bound: time, the flight outputs (40), the
#: plant input (9), the controller's command, error and diagnostics, the validity flag
RECORDED_PER_SAMPLE = 96
#: integration steps one run may take (about an hour of one CPU core)
MAX_STEPS_PER_RUN = 10**8
#: used when the operating system does not say how much memory is available
FALLBACK_MEMORY_BYTES = 4 * 2**30


def available_memory_bytes() -> int:
    """Physical memory available now (``sysconf``), or ``FALLBACK_MEMORY_BYTES``."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return FALLBACK_MEMORY_BYTES


def loop_spec(scenario: Scenario, dt_sample: float, what: str = "controller.sample_rate") -> LoopSpec:
    """The loop of a run whose controller samples every ``dt_sample`` s: the one check
    that the sample period is a whole multiple of the step and the output interval a
    whole multiple of the sample period, and of the run's size. ``what``: the key that
    set the sample period (for the message)."""
    from rlvsim.scenario.schema import timing_problems

    s = scenario.spec.simulation
    problems = timing_problems(s, dt_sample, what)
    if problems:
        field, text = problems[0]
        raise InputError(f"{scenario.source}: {field}: {text}")
    substeps = dt_sample / s.step
    save_every = s.output_interval / dt_sample
    n_blocks = s.duration / s.output_interval
    spec = LoopSpec(
        dt_sample=dt_sample,
        substeps=int(round(substeps)),
        n_blocks=int(round(n_blocks)),
        save_every=int(round(save_every)),
        precision=s.precision,
    )
    steps = spec.n_blocks * spec.save_every * spec.substeps
    if steps > MAX_STEPS_PER_RUN:
        raise InputError(
            f"{scenario.source}: simulation.step: {s.step:g} s over {s.duration:g} s is {steps:.3g} "
            f"integration steps; allowed: at most {MAX_STEPS_PER_RUN:.0e} per run (raise "
            "simulation.step or shorten simulation.duration)"
        )
    return spec


def closed_loop_spec(scenario: Scenario, sample_rate: float | None = None) -> LoopSpec:
    """The loop of a closed-loop run: the scenario's ``[controller]`` sample rate, or
    ``sample_rate`` (Hz: a controller's own)."""
    rate = scenario.spec.controller.sample_rate if sample_rate is None else sample_rate
    return loop_spec(
        scenario, 1.0 / rate, "controller.sample_rate" if sample_rate is None else "the controller's sample_rate"
    )


def open_loop_spec(scenario: Scenario) -> LoopSpec:
    """Open loop: the schedule is sampled at every plant step."""
    return loop_spec(scenario, scenario.spec.simulation.step, "simulation.step")


def check_history_memory(scenario: Scenario, spec: LoopSpec, lanes: int = 1, batch_hint: str = "") -> int:
    """Refuse a run whose recorded history would not fit in half the available memory.

    The history holds ``spec.n_blocks + 1`` samples of ``RECORDED_PER_SAMPLE`` float64
    values for each of ``lanes`` runs computed together. Returns the estimate (bytes)."""
    need = lanes * (spec.n_blocks + 1) * RECORDED_PER_SAMPLE * 8
    budget = available_memory_bytes() // 2
    if need > budget:
        s = scenario.spec.simulation
        batch = f" x {lanes} runs per batch" if lanes > 1 else ""
        raise InputError(
            f"{scenario.source}: simulation.output_interval: the history of {spec.n_blocks + 1} samples "
            f"({RECORDED_PER_SAMPLE} recorded values x 8 bytes{batch}) needs about {need / 2**30:.3g} GiB; "
            f"allowed: {budget / 2**30:.3g} GiB (half the available memory). Decimate: raise "
            f"simulation.output_interval (now {s.output_interval:g} s; a sample every output_interval)"
            f" or shorten simulation.duration{batch_hint}"
        )
    return need


def schedule_of(scenario: Scenario) -> tuple[DeflectionSchedule, ScheduleParams]:
    ol = scenario.spec.open_loop
    if ol is None:
        return DeflectionSchedule(), constant_schedule()
    times, table = ol.table()
    return DeflectionSchedule(interpolation=ol.interpolation), ScheduleParams(
        times=times, deflections=table, throttle=ol.throttle_table()
    )


# ----------------------------------------------------------------------------- the controller's parameters


def _missing_keys(model) -> list[str]:
    return [name for name, f in model.model_fields.items() if f.is_required()]


def controller_section(scenario: Scenario, cls, params=None):
    """The validated parameters of controller class ``cls`` for ``scenario``.

    In order: ``params`` (a dict, or the path of a TOML file holding the section's keys),
    the scenario's ``[controllers.<name>]`` (or its alias, ``[cafhc]``), the sections the
    class also reads (``parameter_sections``). ``None`` for a controller without
    parameters."""
    from rlvsim.config import load_toml, validate

    model = getattr(cls, "Parameters", None)
    name = getattr(cls, "name", cls.__name__)
    if model is None:
        return None
    if params is not None:
        if isinstance(params, (str, Path)):
            data, source = load_toml(params), str(params)
        else:
            data, source = dict(params), f"{scenario.source}: parameters of {name}"
        return validate(model, data, source)
    for key in (name, *getattr(cls, "parameter_sections", ())):
        found = scenario.controller_section(key)
        if found is not None:
            table, path = found
            if not isinstance(table, dict):
                raise InputError(f"{scenario.source}: {path}: must be a table of the controller's parameters")
            return validate(model, table, f"{scenario.source}: {path}")
    missing = _missing_keys(model)
    if not missing:
        return model.model_validate({})
    wanted = " or ".join(f"[controllers.{k}]" for k in (name, *getattr(cls, "parameter_sections", ())))
    raise InputError(
        f"{scenario.source}: {wanted}: the scenario has no parameters for controller {name!r}, and "
        f"{', '.join(missing)} {'has' if len(missing) == 1 else 'have'} no default; add the section "
        f"with {', '.join(missing)}, or pass a parameter file (--controller-params FILE)"
    )


# ----------------------------------------------------------------------------- the design context


@jax.jit
def _measure(x0, p):
    return evaluate(0.0, x0, plant_input(), p)[1]


def design_context(scenario: Scenario, sample_period: float) -> DesignContext:
    """The ``DesignContext`` of ``scenario``: its nominal vehicle and plant, the start, the
    first measurement there, the sample period, the reference; trim and linearisation at
    the initial condition on first use."""
    from rlvsim.sim.linearize import linearize
    from rlvsim.sim.trim import trim

    x0 = scenario.initial_state()
    p = scenario.plant_params(perturbed=False)
    reference = scenario.reference_params() if scenario.has_reference else None
    return DesignContext(
        vehicle=scenario.vehicle,
        plant=p,
        initial_state=x0,
        initial=scenario.initial_conditions(),
        _measure=lambda: _measure(x0, p),
        sample_period=float(sample_period),
        reference=reference,
        source=scenario.source,
        _trim=lambda **kw: trim(scenario, **kw),
        _linearize=lambda **kw: linearize(scenario, **kw),
    )


def _legacy_build(cls) -> bool:
    """Whether ``cls.build`` is the old ``build(parameters, scenario)``."""
    try:
        names = list(inspect.signature(cls.build).parameters)
    except (TypeError, ValueError):
        return False
    return len(names) >= 2 and names[1] == "scenario"


def build_controller(scenario: Scenario, cls, section, dt_sample: float):
    """``cls.build(section, ctx)``; a set-up that fails is reported against the scenario
    (the shipped laws) or at the user's line (``sim.controller_errors``)."""
    from rlvsim.sim.controller_errors import guarded

    name = getattr(cls, "name", cls.__name__)
    if _legacy_build(cls):
        warnings.warn(
            f"controller {name!r}: build(parameters, scenario) is deprecated and will be removed in the "
            "next release; write build(parameters, ctx): ctx is a rlvsim.control.base.DesignContext "
            "(ctx.vehicle, ctx.plant, ctx.measurement, ctx.sample_period, ctx.attitude_model(), "
            "ctx.trim(); docs/controllers.md)",
            DeprecationWarning,
            stacklevel=3,
        )
        arg: Scenario | DesignContext = scenario
    else:
        arg = design_context(scenario, dt_sample)
    try:
        with guarded(cls, "build"):
            return cls.build(section, arg)
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise InputError(f"{scenario.source}: controllers.{name}: the controller's set-up failed: {exc}") from None


# ----------------------------------------------------------------------------- prepare


def _plant_meta(scenario: Scenario, controller: str, sample_rate, ctrl=None, attrs=()) -> RunMeta:
    diagnostics = tuple((k, tuple(v[0]), v[1], v[2]) for k, v in (getattr(ctrl, "DIAGNOSTICS", None) or {}).items())
    return RunMeta(
        scenario=scenario.name,
        vehicle=scenario.vehicle_name,
        controller=controller,
        earth_model=scenario.spec.earth.model,
        step_s=scenario.spec.simulation.step,
        sample_rate_hz=sample_rate,
        tracks_reference=bool(getattr(ctrl, "tracks_reference", True)),
        diagnostics=diagnostics,
        has_throttle=scenario.vehicle.propulsion is not None,
        attrs=tuple(attrs),
        duration_s=float(scenario.spec.simulation.duration),
    )


def prepare(
    scenario: Scenario | str | Path,
    controller: str | type = "cafhc",
    parameters: Mapping[str, Any] | str | Path | None = None,
    *,
    chunk_blocks: int = 0,
    checkpoint: bool = False,
) -> ClosedLoop:
    """The ``ClosedLoop`` of ``scenario`` (a ``Scenario``, shipped name or TOML path) flown
    by ``controller``: a registered name (``rlvsim list``), ``path/to/file.py:ClassName``,
    a controller class, or ``none`` (the open-loop schedule). ``parameters``: the controller's parameters (a
    dict or a TOML file) instead of the scenario's ``[controllers.<name>]``.
    ``chunk_blocks``: run on the host in chunks of that many output intervals (one compiled
    chunk serves every duration; not traceable). ``checkpoint``: for reverse mode
    (``jax.grad`` through ``run``), keep the loop's carry only at about ``2 sqrt(N)``
    checkpoints of an ``N``-interval run and recompute the samples between them
    (``closed_loop.advance``): memory grows as the square root of the horizon."""
    from rlvsim.control.registry import resolve
    from rlvsim.sim.trim import trim_in_loop

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if controller == "none":
        schedule, schedule_params = schedule_of(scenario)
        spec = open_loop_spec(scenario)
        plant, chain, chain_params = scenario.realism(spec.dt_sample, scenario.plant_params())
        return ClosedLoop(
            plant=plant,
            x0=scenario.initial_state(),
            cparams=schedule_params,
            controller=schedule,
            spec=spec,
            realism=chain,
            realism_params=chain_params,
            chunk_blocks=chunk_blocks,
            checkpoint=checkpoint,
            meta=_plant_meta(scenario, "none", None, None),
        )
    cls = resolve(controller)
    section = controller_section(scenario, cls, parameters)
    default_dt = 1.0 / scenario.spec.controller.sample_rate
    ctrl, cparams = build_controller(scenario, cls, section, default_dt)
    own_rate = getattr(ctrl, "sample_rate", None)
    spec = closed_loop_spec(scenario, own_rate)
    name = getattr(ctrl, "name", None) or (controller if isinstance(controller, str) else controller.__name__)
    plant, chain, chain_params = scenario.realism(spec.dt_sample, scenario.plant_params())
    x0 = scenario.initial_state()
    rparams = scenario.reference_params()
    attrs = []
    request = ctrl.trim_request(cparams) if hasattr(ctrl, "trim_request") else None
    if request is not None:
        untrimmed = ClosedLoop(
            plant=plant, x0=x0, cparams=cparams, rparams=rparams, controller=ctrl, spec=spec
        )  # ideal instruments
        found = trim_in_loop(untrimmed, request, scenario.initial_conditions())
        x0, cparams = found.state, found.params
        attrs = (
            [("trim_pitch_deg", float(np.degrees(found.pitch)))]
            + [(f"trim_{k}", v) for k, v in found.values.items()]
            + [("trim_residual_max", float(np.max(np.abs(found.residual))))]
        )
    elif hasattr(ctrl, "initial_state"):  # the hook of the previous interface
        warnings.warn(
            f"controller {name!r}: initial_state(params, scenario) is deprecated; ask for a trim with "
            "trim_request (docs/controllers.md)",
            DeprecationWarning,
            stacklevel=2,
        )
        x0 = ctrl.initial_state(cparams, scenario)
    rate = scenario.spec.controller.sample_rate if own_rate is None else own_rate
    return ClosedLoop(
        plant=plant,
        x0=x0,
        cparams=cparams,
        rparams=rparams,
        realism_params=chain_params,
        controller=ctrl,
        realism=chain,
        spec=spec,
        chunk_blocks=chunk_blocks,
        checkpoint=checkpoint,
        meta=_plant_meta(scenario, name, float(rate), ctrl, attrs),
    )


__all__ = [
    "prepare",
    "design_context",
    "controller_section",
    "closed_loop_spec",
    "open_loop_spec",
    "loop_spec",
    "check_history_memory",
    "INTEGRATOR",
]


def controller_params(scenario: Scenario, controller_name: str | type, params=None):
    """The controller object and its parameters (``build``) for a closed-loop scenario,
    without the rest of ``prepare``. ``controller_name``: a registered name,
    ``path/to/file.py:ClassName`` or a controller class."""
    from rlvsim.control.registry import resolve

    cls = resolve(controller_name)
    return build_controller(
        scenario, cls, controller_section(scenario, cls, params), 1.0 / scenario.spec.controller.sample_rate
    )

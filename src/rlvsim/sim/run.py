"""Run a scenario: build the engine's inputs, run the loop, return a result."""

from __future__ import annotations

import os
from functools import partial

import jax
import numpy as np

from rlvsim.control.open_loop import DeflectionSchedule, ScheduleParams, constant_schedule
from rlvsim.dynamics.rigid_body import evaluate, plant_input
from rlvsim.scenario import Scenario, load_scenario
from rlvsim.sim.engine import LoopSpec, run_loop
from rlvsim.sim.result import SimulationResult, flight_dataset
from rlvsim.sim.status import Status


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


def _check_steps(scenario: Scenario, spec: LoopSpec) -> LoopSpec:
    from rlvsim.config import InputError

    steps = spec.n_blocks * spec.save_every * spec.substeps
    if steps > MAX_STEPS_PER_RUN:
        s = scenario.spec.simulation
        raise InputError(f"{scenario.source}: simulation.step: {s.step:g} s over {s.duration:g} s is {steps:.3g} "
                         f"integration steps; allowed: at most {MAX_STEPS_PER_RUN:.0e} per run (raise "
                         "simulation.step or shorten simulation.duration)")
    return spec


def check_history_memory(scenario: Scenario, spec: LoopSpec, lanes: int = 1, batch_hint: str = "") -> int:
    """Refuse a run whose recorded history would not fit in half the available memory.

    The history holds ``spec.n_blocks + 1`` samples of ``RECORDED_PER_SAMPLE`` float64
    values for each of ``lanes`` runs computed together. Returns the estimate (bytes)."""
    from rlvsim.config import InputError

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
            f" or shorten simulation.duration{batch_hint}")
    return need


def open_loop_spec(scenario: Scenario) -> LoopSpec:
    """Open loop: the schedule is sampled at every plant step."""
    s = scenario.spec.simulation
    save_every = int(round(s.output_interval / s.step))
    n_blocks = int(round(s.duration / s.output_interval))
    return _check_steps(scenario, LoopSpec(dt_sample=s.step, substeps=1, n_blocks=n_blocks, save_every=save_every))


def schedule_of(scenario: Scenario) -> tuple[DeflectionSchedule, ScheduleParams]:
    ol = scenario.spec.open_loop
    if ol is None:
        return DeflectionSchedule(), constant_schedule()
    times, table = ol.table()
    return DeflectionSchedule(interpolation=ol.interpolation), ScheduleParams(times=times, deflections=table,
                                                                              throttle=ol.throttle_table())


def simulate_open_loop(scenario: Scenario | str) -> SimulationResult:
    """Fly a scenario with its scheduled (or zero) deflections and no controller."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    controller, cparams = schedule_of(scenario)
    spec = open_loop_spec(scenario)
    check_history_memory(scenario, spec)
    carry, recs = run_loop(scenario.plant_params(), scenario.initial_state(), controller, cparams,
                           controller.init(cparams, None), spec)
    t, meas, _u, _info, ok = recs
    status = Status(int(carry.status))
    t_fail = None if status == Status.COMPLETED else float(carry.t_fail)
    attrs = {"scenario": scenario.name, "vehicle": scenario.vehicle_name, "controller": "none",
             "earth_model": scenario.spec.earth.model, "status": status.name,
             "status_description": status.description, "integrator": "rk4",
             "step_s": scenario.spec.simulation.step}
    if t_fail is not None:
        attrs["t_fail_s"] = t_fail
    ds = flight_dataset(np.asarray(t), meas, ok, attrs)
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=scenario.name, controller="none")




@jax.jit
def _initial_measurement(x0, p):
    return evaluate(0.0, x0, plant_input(), p)[1]


@partial(jax.jit, static_argnums=0)
def _controller_init(controller, cparams, meas0):
    return controller.init(cparams, meas0)


def closed_loop_spec(scenario: Scenario, sample_rate: float | None = None) -> LoopSpec:
    """The loop of a closed-loop run: the scenario's ``[controller]`` sample rate, or
    ``sample_rate`` (Hz: a controller's own, ``DavemlAutopilot.sample_rate``)."""
    s = scenario.spec.simulation
    dt_sample = 1.0 / (scenario.spec.controller.sample_rate if sample_rate is None else sample_rate)
    substeps = dt_sample / s.step
    save_every = s.output_interval / dt_sample
    n_blocks = s.duration / s.output_interval
    for name, k in (("controller.sample_rate: the sample period must be a whole multiple of simulation.step",
                     substeps),
                    ("simulation.output_interval: must be a whole multiple of the controller's sample period",
                     save_every)):
        if abs(k - round(k)) > 1e-6 * max(1.0, k) or round(k) < 1:
            from rlvsim.config import InputError
            raise InputError(f"{scenario.source}: {name}")
    return _check_steps(scenario, LoopSpec(dt_sample=dt_sample, substeps=int(round(substeps)),
                                           n_blocks=int(round(n_blocks)), save_every=int(round(save_every))))


def controller_section(scenario: Scenario, cls, params=None):
    """The validated parameters of controller class ``cls`` for ``scenario``.

    In order: ``params`` (a dict, or the path of a TOML file holding the section's keys),
    the scenario's ``[controllers.<name>]``, the sections the class also reads
    (``parameter_sections``), under ``[controllers]`` or at the top level of the file (the
    paper's legacy ``[cafhc]``, the F-16 cases' ``[daveml_controller]``). ``None`` for a
    controller without parameters."""
    from pathlib import Path

    from rlvsim.config import InputError, load_toml, validate

    from pydantic import BaseModel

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
    sections = scenario.spec.controllers or {}
    for key in (name, *getattr(cls, "parameter_sections", ())):
        if key in sections:
            return _validate_section(model, sections[key], f"{scenario.source}: controllers.{key}")
        top = getattr(scenario.spec, key, None)  # a top-level section: [cafhc], [daveml_controller]
        if isinstance(top, BaseModel) and isinstance(top, model):
            return top
    try:
        return model.model_validate({})
    except Exception:
        wanted = " or ".join(f"[controllers.{k}]" for k in (name, *getattr(cls, "parameter_sections", ())))
        raise InputError(f"{scenario.source}: {wanted}: the scenario has no parameters for controller {name!r}; "
                         f"add the section, or pass a parameter file (--controller-params FILE)") from None


def _validate_section(model, data, source):
    from rlvsim.config import InputError, validate

    if not isinstance(data, dict):
        raise InputError(f"{source}: must be a table of the controller's parameters")
    return validate(model, data, source)


def controller_params(scenario: Scenario, controller_name: str, params=None):
    """The controller object and its parameters (``build``) for a closed-loop scenario.
    ``controller_name``: a registered name or ``path/to/file.py:ClassName``."""
    from rlvsim.config import InputError
    from rlvsim.control.registry import resolve

    cls = resolve(controller_name)
    section = controller_section(scenario, cls, params)
    try:
        return cls.build(section, scenario)
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        name = getattr(cls, "name", controller_name)
        raise InputError(f"{scenario.source}: controllers.{name}: the controller's set-up failed: {exc}") from None


_TO_EDGE = {"rad": ("deg", 180.0 / np.pi), "rad/s": ("deg/s", 180.0 / np.pi), "rad/s2": ("deg/s2", 180.0 / np.pi)}


def record_diagnostics(ds, info: dict, keep, declared: dict) -> None:
    """Add a controller's diagnostics to ``ds``, one variable per ``info`` key (the
    simulation's own ``command`` and ``error`` are already there).

    ``declared``: the controller's ``DIAGNOSTICS``, ``key -> (dims after time, SI unit,
    long name)``; angles are converted to degrees here, at the edge. An undeclared key
    is recorded as it is, with generic dimension names and no unit."""
    for key, value in info.items():
        if key in ("command", "error"):
            continue
        arr = np.asarray(value)[keep]
        dims, unit, long_name = declared.get(key, (tuple(f"{key}_dim{i}" for i in range(arr.ndim - 1)), "", key))
        if len(dims) != arr.ndim - 1:
            raise ValueError(f"controller diagnostic {key!r}: declared dims {dims} do not fit shape {arr.shape[1:]}")
        edge_unit, scale = _TO_EDGE.get(unit, (unit, 1.0))
        ds[key] = (("time", *dims), arr * scale if scale != 1.0 else arr, {"units": edge_unit, "long_name": long_name})


def simulate(scenario: Scenario | str, controller: str = "cafhc", params=None) -> SimulationResult:
    """Fly ``scenario`` with ``controller``: a registered name (``rlvsim list``), a
    ``path/to/file.py:ClassName``, or ``none`` (open loop). ``params``: the controller's
    parameters as a dict or a TOML file, instead of the scenario's ``[controllers.<name>]``."""
    from rlvsim.sim.result import R2D, SimulationResult
    from rlvsim.control.setup import sensor_of

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if controller == "none":
        return simulate_open_loop(scenario)
    ctrl, cparams = controller_params(scenario, controller, params)
    controller = getattr(ctrl, "name", controller)
    rparams = scenario.reference_params()
    sample_rate = getattr(ctrl, "sample_rate", None)
    spec = closed_loop_spec(scenario, sample_rate)
    check_history_memory(scenario, spec)
    p = scenario.plant_params()
    # a controller that trims the vehicle first (the DAVE-ML autopilot) gives the start
    x0 = ctrl.initial_state(cparams, scenario) if hasattr(ctrl, "initial_state") else scenario.initial_state()
    meas0 = _initial_measurement(x0, p)
    sensor, sparams = sensor_of(scenario.spec.measurement, spec.dt_sample)
    s0 = None if sensor is None else sensor.init(sparams, meas0)
    carry, recs = run_loop(p, x0, ctrl, cparams, _controller_init(ctrl, cparams, meas0), spec, sensor=sensor,
                           sparams=sparams, s0=s0, rparams=rparams)
    t, meas, _u, info, ok = recs
    status = Status(int(carry.status))
    t_fail = None if status == Status.COMPLETED else float(carry.t_fail)
    attrs = {"scenario": scenario.name, "vehicle": scenario.vehicle_name, "controller": controller,
             "earth_model": scenario.spec.earth.model, "status": status.name,
             "status_description": status.description, "integrator": "rk4", "step_s": scenario.spec.simulation.step,
             "sample_rate_hz": scenario.spec.controller.sample_rate if sample_rate is None else sample_rate,
             "deflection_limit_deg": float(np.degrees(np.max(np.asarray(p.vehicle.actuators.position_limit)))),
             "deflection_limits_deg": [float(v) for v in np.degrees(np.asarray(p.vehicle.actuators.position_limit))],
             "deflection_rate_limits_deg_s": [float(v) for v in np.degrees(np.asarray(p.vehicle.actuators.rate_limit))],
             "n_regularised_inverse": int(getattr(carry.c, "n_regularised", 0))}
    if t_fail is not None:
        attrs["t_fail_s"] = t_fail
    ds = flight_dataset(np.asarray(t), meas, ok, attrs)
    keep = np.asarray(ok, dtype=bool)
    att = np.stack([np.asarray(meas.roll), np.asarray(meas.pitch), np.asarray(meas.yaw)], axis=-1)[keep] * R2D
    ds["attitude"] = (("time", "channel"), att, {"units": "deg", "long_name": "roll, pitch, yaw angles"})
    if getattr(ctrl, "tracks_reference", True):
        ds["command"] = (("time", "channel"), np.asarray(info["command"])[keep] * R2D,
                         {"units": "deg", "long_name": "attitude command"})
        ds["error"] = (("time", "channel"), np.asarray(info["error"])[keep] * R2D,
                       {"units": "deg", "long_name": "tracking error, command - attitude"})
    ds["deflection_command"] = (("time", "surface"), np.asarray(_u.deflection_command)[keep] * R2D,
                                {"units": "deg", "long_name": "commanded deflection"})
    if p.vehicle.propulsion is not None:
        ds["throttle"] = (("time",), np.asarray(_u.throttle)[keep], {"units": "1", "long_name": "throttle command"})
    record_diagnostics(ds, info, keep, getattr(ctrl, "DIAGNOSTICS", {}))
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=scenario.name, controller=controller)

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
    return DeflectionSchedule(interpolation=ol.interpolation), ScheduleParams(times=times, deflections=table)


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


def closed_loop_spec(scenario: Scenario) -> LoopSpec:
    s = scenario.spec.simulation
    dt_sample = 1.0 / scenario.spec.controller.sample_rate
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


def controller_params(scenario: Scenario, controller_name: str):
    """The controller object and its parameters for a closed-loop scenario."""
    from rlvsim.config import InputError
    from rlvsim.control.cafhc import CafhcParams
    from rlvsim.control.registry import controller_names, controllers
    from rlvsim.control.setup import fuzzy_sets_of, gains_of

    CONTROLLERS = controllers()
    if controller_name not in CONTROLLERS:
        raise InputError(f"controller: unknown controller {controller_name!r}; allowed: {', '.join(controller_names())}")
    c = scenario.spec.cafhc
    if c is None:
        raise InputError(f"{scenario.source}: [cafhc]: the scenario has no controller gains; "
                         f"add a [cafhc] section to fly it with {controller_name!r}")
    ctrl = CONTROLLERS[controller_name](region_variable=c.region_variable)
    params = CafhcParams(nominal=scenario.vehicle, gains=gains_of(c), sets=fuzzy_sets_of(c),
                         command=scenario.spec.command.params(), Rx=c.Rx, R0=c.R0,
                         boundary_layer=c.boundary_layer, regularisation=c.regularisation,
                         dt=1.0 / scenario.spec.controller.sample_rate)
    return ctrl, params


def simulate(scenario: Scenario | str, controller: str = "cafhc") -> SimulationResult:
    """Fly ``scenario`` with ``controller`` (``cafhc``, ``afhc`` or ``none``)."""
    from rlvsim.sim.result import R2D, SimulationResult
    from rlvsim.control.setup import sensor_of

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if controller == "none":
        return simulate_open_loop(scenario)
    ctrl, cparams = controller_params(scenario, controller)
    spec = closed_loop_spec(scenario)
    check_history_memory(scenario, spec)
    p = scenario.plant_params()
    x0 = scenario.initial_state()
    meas0 = _initial_measurement(x0, p)
    sensor, sparams = sensor_of(scenario.spec.measurement, spec.dt_sample)
    s0 = None if sensor is None else sensor.init(sparams, meas0)
    carry, recs = run_loop(p, x0, ctrl, cparams, _controller_init(ctrl, cparams, meas0), spec, sensor=sensor,
                           sparams=sparams, s0=s0)
    t, meas, _u, info, ok = recs
    status = Status(int(carry.status))
    t_fail = None if status == Status.COMPLETED else float(carry.t_fail)
    attrs = {"scenario": scenario.name, "vehicle": scenario.vehicle_name, "controller": controller,
             "earth_model": scenario.spec.earth.model, "status": status.name,
             "status_description": status.description, "integrator": "rk4", "step_s": scenario.spec.simulation.step,
             "sample_rate_hz": scenario.spec.controller.sample_rate,
             "deflection_limit_deg": float(np.degrees(np.max(np.asarray(scenario.vehicle.actuators.position_limit)))),
             "n_regularised_inverse": int(carry.c.n_regularised)}
    if t_fail is not None:
        attrs["t_fail_s"] = t_fail
    ds = flight_dataset(np.asarray(t), meas, ok, attrs)
    keep = np.asarray(ok, dtype=bool)
    att = np.stack([np.asarray(meas.roll), np.asarray(meas.pitch), np.asarray(meas.yaw)], axis=-1)[keep] * R2D
    ds["attitude"] = (("time", "channel"), att, {"units": "deg", "long_name": "roll, pitch, yaw angles"})
    ds["command"] = (("time", "channel"), np.asarray(info["command"])[keep] * R2D,
                     {"units": "deg", "long_name": "attitude command"})
    ds["error"] = (("time", "channel"), np.asarray(info["error"])[keep] * R2D,
                   {"units": "deg", "long_name": "tracking error, command - attitude"})
    ds["tau"] = (("time",), np.asarray(info["tau"])[keep], {"units": "1", "long_name": "blend weight tau, eq. (62)"})
    ds["deflection_command"] = (("time", "surface"), np.asarray(_u.deflection_command)[keep] * R2D,
                                {"units": "deg", "long_name": "commanded deflection"})
    for key, long_name in (("theta_f_norm", "norm of the fuzzy parameters theta_f"),
                           ("theta_g_norm", "norm of the fuzzy parameters theta_g"),
                           ("m_f_norm", "norm of the boundary estimates m_f"),
                           ("m_g_norm", "norm of the boundary estimates m_g")):
        ds[key] = (("time",), np.asarray(info[key])[keep], {"units": "1", "long_name": long_name})
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=scenario.name, controller=controller)

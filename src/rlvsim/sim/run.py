"""Run a scenario: build the engine's inputs, run the loop, return a result."""

from __future__ import annotations

from functools import partial

import jax
import numpy as np

from rlvsim.control.open_loop import DeflectionSchedule, ScheduleParams, constant_schedule
from rlvsim.dynamics.rigid_body import evaluate, plant_input
from rlvsim.scenario import Scenario, load_scenario
from rlvsim.sim.engine import LoopSpec, run_loop
from rlvsim.sim.result import SimulationResult, flight_dataset
from rlvsim.sim.status import Status


def open_loop_spec(scenario: Scenario) -> LoopSpec:
    """Open loop: the schedule is sampled at every plant step."""
    s = scenario.spec.simulation
    save_every = int(round(s.output_interval / s.step))
    n_blocks = int(round(s.duration / s.output_interval))
    return LoopSpec(dt_sample=s.step, substeps=1, n_blocks=n_blocks, save_every=save_every)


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
    return LoopSpec(dt_sample=dt_sample, substeps=int(round(substeps)), n_blocks=int(round(n_blocks)),
                    save_every=int(round(save_every)))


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
    ctrl = CONTROLLERS[controller_name](region_variable=c.region_variable, fuzzy_input=c.fuzzy_input)
    i = scenario.spec.initial
    params = CafhcParams(nominal=scenario.vehicle, gains=gains_of(c), sets=fuzzy_sets_of(c, (i.roll, i.pitch, i.yaw)),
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
             "deflection_limit_deg": float(np.degrees(np.max(np.asarray(p.vehicle.actuators.position_limit)))),
             "deflection_limits_deg": [float(v) for v in np.degrees(np.asarray(p.vehicle.actuators.position_limit))],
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
    for key, long_name in (("u_T", "tracking controller's deflection u_T, eq. (25)"),
                           ("u_H", "stabilisation controller's deflection u_H, eq. (49)")):
        ds[key] = (("time", "surface"), np.asarray(info[key])[keep] * R2D, {"units": "deg", "long_name": long_name})
    ds["eps_F_norm"] = (("time",), np.linalg.norm(np.asarray(info["eps_F"])[keep], axis=-1) * R2D,
                        {"units": "deg/s", "long_name": "norm of the identification error eps_F, eq. (34)"})
    for key, long_name in (("theta_f_norm", "norm of the fuzzy parameters theta_f"),
                           ("theta_g_norm", "norm of the fuzzy parameters theta_g"),
                           ("m_f_norm", "norm of the boundary estimates m_f"),
                           ("m_g_norm", "norm of the boundary estimates m_g"),
                           ("xi_max", "largest fuzzy basis function, eq. (23)")):
        ds[key] = (("time",), np.asarray(info[key])[keep], {"units": "1", "long_name": long_name})
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=scenario.name, controller=controller)

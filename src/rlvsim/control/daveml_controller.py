"""Controllers written in DAVE-ML: NASA's F-16 autopilot and stability augmentation.

``F16_control.dml`` (altitude, airspeed and course hold, lateral-offset capture) and
``F16_gnc.dml`` (the same with circling guidance about the North Pole or the
equator/date-line point) are static DAVE-ML models: no internal states. The
controller here evaluates the file, through the DAVE-ML reader, at every sample: it
converts the plant's measurement (SI) to the file's units, feeds the case's commands
(from ``DavemlAutopilotParams``), and converts the file's outputs (elevator, aileron,
rudder in deg, power-lever angle PLA in %) to a ``PlantInput``: deflections
[aileron, elevator, rudder] in rad in the model's sign convention, ``throttle`` =
PLA / 100. All DAVE-ML-specific logic of a controller lives in this module.

What each case feeds the file (docs/verification.md, NESC check cases 11-16):

* pilot inputs ``pilotControl_*`` = 0; the trimmed stick and throttle
  (``trimmedPilotControl_long`` / ``_throttle``) from the trim (``trim_level``);
* ``stabilityAugmentationOn_disc``, ``autopilotOn_disc`` (1/0), and for ``F16_gnc.dml``
  ``selectCircumnavigator_disc`` (1: North Pole, 0: equator/date line);
* commands: equivalent airspeed (kt), altitude (ft), base course (deg), each a base
  value plus an optional step at a time; ``lateralDeviationError`` (ft, + right of the
  desired track): 0 (cases 13.1-13.3), or, with ``cross_track`` on (case 13.4), the
  cross-track distance right of the base-course line through the start point,
  integrated in the controller's state as |V_ground| sin(chi - chi_base) (forward Euler
  at the sample rate), less a track offset stepped at a time;
* feedback: altitude MSL (ft), equivalent airspeed V_T sqrt(rho / rho_SL) (kt, rho_SL of
  US76), alpha, beta, roll, pitch, yaw (deg), body rates p, q, r (rad/s; relative to
  the Earth, i.e. the air mass, by default: ``body_rates``), latitude and longitude (deg).

The controller follows ``rlvsim.control.base`` and is registered as ``daveml``
(``rlvsim run nesc_case_13p1 --controller daveml``, ``rlvsim.simulate(..., "daveml")``):
``Parameters`` is the ``[daveml_controller]`` section (or ``[controllers.daveml]``, or a
parameter file), ``build`` trims the vehicle at the start point (``setup``), and the
optional hooks of the interface give the trimmed start (``initial_state``) and the
sample rate (``sample_rate``); ``init(params, meas)`` and ``step(params, state, t,
meas, ref=None)``. ``ref`` (an attitude reference) is ignored (``tracks_reference =
False``): the commands are the parameters'. ``simulate_daveml`` flies the same
controller in chunks of one compiled loop, for the NESC check cases.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, ClassVar, Literal

import jax
import jax.numpy as jnp

from rlvsim import linalg3 as la
from rlvsim._pytree import pytree_dataclass
from rlvsim.config import InputError, Q, Strict
from rlvsim.dynamics.rigid_body import (
    FlightOutputs,
    PlantParams,
    PlantState,
    evaluate,
    local_frame,
    plant_input,
    transport_rate_N,
)
from rlvsim.dynamics.rotations import dcm_from_euler, euler_rates_to_body
from rlvsim.environment.earth import EarthModel, omega_EI_I
from rlvsim.units import DEG, FT, KNOT

#: DAVE-ML outputs (deg, deg, deg, %) -> plant inputs
_OUTPUTS = ("ail", "el", "rdr", "PWR")


@functools.lru_cache(maxsize=None)
def _compiled(file: str):
    from pathlib import Path

    from rlvsim.vehicle.daveml import load_daveml, shipped_daveml
    from rlvsim.vehicle.daveml.model import SHIPPED

    model = load_daveml(shipped_daveml(file) if file in SHIPPED else Path(file))
    for k in _OUTPUTS:
        if k not in model.outputs:
            raise InputError(f"{file}: the controller model has no output {k!r}; rlvsim needs "
                             f"{', '.join(_OUTPUTS)} (varIDs)")
    return model, model.compile(variables=list(_OUTPUTS))


@pytree_dataclass
class StepCommand:
    """``value`` before ``time`` (s), ``value + step`` from it on (SI units)."""

    value: jnp.ndarray
    step: jnp.ndarray = 0.0
    time: jnp.ndarray = jnp.inf

    def at(self, t):
        return self.value + jnp.where(t >= self.time - 1e-9, self.step, 0.0)


@pytree_dataclass
class DavemlAutopilotParams:
    """The numbers the DAVE-ML controller is fed besides the measurement (SI, rad).

    ``airspeed`` equivalent airspeed command (m/s); ``altitude`` (m MSL); ``course``
    base course (rad); ``track_offset``: desired track moved this far right (m);
    ``throttle_trim`` (0..1), ``long_stick_trim`` (-1..1, + aft); ``dt`` the sample period
    (s) of the cross-track integration.
    """

    sas_on: jnp.ndarray
    autopilot_on: jnp.ndarray
    throttle_trim: jnp.ndarray
    long_stick_trim: jnp.ndarray
    airspeed: StepCommand
    altitude: StepCommand
    course: StepCommand
    track_offset: StepCommand
    dt: float
    earth: EarthModel
    cross_track_on: jnp.ndarray = 0.0
    circumnavigator: jnp.ndarray = 1.0
    rho_sl: float = 1.225
    #: the trimmed start (``PlantState``) of the run, from ``build``
    start: Any = None


@dataclasses.dataclass(frozen=True)
class DavemlAutopilot:
    """A static DAVE-ML controller file evaluated at each sample (hashable: static).

    ``file``: a shipped name (``F16_control``, ``F16_gnc``) or a path.
    ``body_rates``: the body rates fed as p, q, r: relative to the Earth (the air
    mass; default), the inertial frame, or local NED.
    """

    file: str = "F16_control"
    body_rates: Literal["earth", "inertial", "ned"] = "earth"
    sample_rate: float = 200.0
    name: str = "daveml"

    #: the scenario section when ``[controllers.daveml]`` is absent
    parameter_sections: ClassVar[tuple[str, ...]] = ("daveml_controller",)
    #: the commands are the parameters'; no attitude reference is tracked
    tracks_reference: ClassVar[bool] = False
    DIAGNOSTICS: ClassVar[dict] = {
        "power_lever_angle": ((), "1", "power-lever angle command of the DAVE-ML controller (PLA / 100)"),
        "lateral_deviation": ((), "m", "lateral deviation fed to the controller, + right of the desired track"),
    }

    @classmethod
    def build(cls, parameters, scenario):
        """Trim at the scenario's start point with the controller in its mode (``setup``);
        returns the controller and its parameters, the trimmed start among them."""
        ctrl, params, _, x0, _ = setup(scenario, parameters)
        return ctrl, dataclasses.replace(params, start=x0)

    def initial_state(self, params: DavemlAutopilotParams, scenario):
        """The state the run starts from: the trim of ``build``."""
        return params.start

    def init(self, params: DavemlAutopilotParams, meas: FlightOutputs):
        return jnp.zeros(())  # cross-track distance right of the base-course line (m)

    def inputs(self, params: DavemlAutopilotParams, t, meas: FlightOutputs, cross_track, rates) -> dict:
        """The file's inputs (its own units) at ``t``."""
        model, _ = _compiled(self.file)
        eas = meas.true_airspeed * jnp.sqrt(meas.density / params.rho_sl)
        x = {
            "throttle": 0.0, "longStk": 0.0, "latStk": 0.0, "pedal": 0.0,
            "sasOn": params.sas_on, "apOn": params.autopilot_on,
            "keasCmd": params.airspeed.at(t) / KNOT, "altCmd": params.altitude.at(t) / FT,
            "altMsl": meas.altitude / FT, "Vequiv": eas / KNOT,
            "alpha": meas.alpha / DEG, "beta": meas.beta / DEG,
            "phi": meas.roll / DEG, "theta": meas.pitch / DEG, "psi": meas.yaw / DEG,
            "pb": rates[0], "qb": rates[1], "rb": rates[2],
            "throttleTrim": params.throttle_trim, "longStkTrim": params.long_stick_trim,
            "latOffset": params.cross_track_on * (cross_track - params.track_offset.at(t)) / FT,
            "baseChiCmd": params.course.at(t) / DEG,
            "circlePoleSW": params.circumnavigator,
            "ownshipN_deg": meas.latitude / DEG, "ownshipE_deg": meas.longitude / DEG,
        }
        return {k: v for k, v in x.items() if k in model.inputs}

    def command(self, params, t, meas: FlightOutputs, cross_track, rates):
        """(PlantInput, the file's outputs) for one sample."""
        _, fn = _compiled(self.file)
        out = fn(self.inputs(params, t, meas, cross_track, rates))
        deflection = jnp.stack([out["ail"], out["el"], out["rdr"]]) * DEG
        return plant_input(deflection_command=deflection, throttle=out["PWR"] / 100.0), out

    def step(self, params: DavemlAutopilotParams, state, t, meas: FlightOutputs, ref=None):
        rates = _rates(self.body_rates, params, meas)
        u, out = self.command(params, t, meas, state, rates)
        v = meas.velocity_ned
        ground = jnp.sqrt(v[0] ** 2 + v[1] ** 2)
        chi = jnp.arctan2(v[1], v[0])
        new = state + params.dt * ground * jnp.sin(chi - params.course.value)
        info = {"power_lever_angle": out["PWR"] / 100.0,
                "lateral_deviation": params.cross_track_on * (state - params.track_offset.at(t))}
        return new, u, info


def _rates(kind: str, params: DavemlAutopilotParams, meas: FlightOutputs):
    """Body rates (rad/s) relative to ``kind`` from the measurement: the Euler rates give
    the rates relative to local NED; adding the transport rate gives those relative to
    the Earth; the inertial ones are measured."""
    if kind == "inertial":
        return meas.omega_BI_B
    w_BN_B = euler_rates_to_body(meas.roll, meas.pitch, meas.euler_rates)
    if kind == "ned":
        return w_BN_B
    if kind == "earth":
        w_NE_N = transport_rate_N(params.earth, meas.latitude, meas.altitude, meas.velocity_ned)
        return w_BN_B + la.mv(dcm_from_euler(meas.roll, meas.pitch, meas.yaw), w_NE_N)
    raise ValueError(f"body_rates: {kind!r}; allowed: earth, inertial, ned")


# ----------------------------------------------------------------------------- scenario section

class DavemlControllerSection(Strict):
    """``[daveml_controller]`` of a scenario: fly it with a DAVE-ML controller.

    Commands not given are the start point's: ``altitude_command`` the initial altitude,
    ``course_command`` the initial yaw, ``airspeed_command`` the (trimmed) equivalent
    airspeed. Each may step by ``*_step`` at ``*_step_time``; ``track_offset`` moves the
    desired track to the right at ``track_offset_time`` (with ``cross_track``). ``trim``: trim wings level,
    level and unaccelerated at the start point (pitch, throttle and stick free; the
    controller in the case's mode, so the start is an equilibrium of the closed loop)
    before the run (``trim_level``).
    """

    file: str = "F16_control"
    sample_rate: Q("frequency", gt=0, le=1e5) = 100.0
    stability_augmentation: bool = False
    autopilot: bool = False
    circumnavigator: Literal["north_pole", "equator_date_line"] = "north_pole"
    body_rates: Literal["earth", "inertial", "ned"] = "earth"
    trim: bool = True
    #: feed the integrated cross-track distance as ``lateralDeviationError`` (else 0)
    cross_track: bool = False
    throttle_trim: Q("dimensionless", ge=0, le=1) = None
    long_stick_trim: Q("dimensionless", ge=-1, le=1) = None
    airspeed_command: Q("velocity", gt=0) = None
    altitude_command: Q("length") = None
    course_command: Q("angle") = None
    airspeed_step: Q("velocity") = 0.0
    airspeed_step_time: Q("time", ge=0) = float("inf")
    altitude_step: Q("length") = 0.0
    altitude_step_time: Q("time", ge=0) = float("inf")
    course_step: Q("angle") = 0.0
    course_step_time: Q("time", ge=0) = float("inf")
    track_offset: Q("length") = 0.0
    track_offset_time: Q("time", ge=0) = float("inf")


DavemlAutopilot.Parameters = DavemlControllerSection
#: found by the registry (``rlvsim.control.registry``)
CONTROLLER = DavemlAutopilot


# ----------------------------------------------------------------------------- trim

def _vned_rate(earth, t, x: PlantState, xdot: PlantState):
    """d/dt of the Earth-relative velocity in local NED (m/s^2) along ``xdot``."""

    def v_ned(t, position_I, velocity_I):
        _, _, _, _, C_NI = local_frame(earth, t, position_I)
        return la.mv(C_NI, velocity_I - la.cross(omega_EI_I(earth), position_I))

    _, rate = jax.jvp(v_ned, (t, x.position_I, x.velocity_I), (1.0, xdot.position_I, xdot.velocity_I))
    return rate


def trim_residual(controller: DavemlAutopilot, params: DavemlAutopilotParams, plant: PlantParams, start: dict, z):
    """Residual of level, unaccelerated flight at ``z`` = (pitch rad, throttle trim,
    stick trim): d v_ned/dt (m/s^2) and d omega_BI_B/dt (rad/s^2), 6 components, with the
    controller in the mode of ``params`` (SAS and autopilot as the case flies them, the
    commands at their t = 0 values) and the surfaces at its output. ``start``: the
    keyword arguments of ``initial_state`` but ``pitch`` (rates relative to local NED).

    With the autopilot on, its type-0 LQR sees the trim point's offsets from the file's
    design point (``trimmedAlpha``, ``trimmedTheta`` = 2.6538 deg); the trim inputs
    absorb them, so the trimmed state is an equilibrium of the closed loop."""
    from rlvsim.dynamics.initial import initial_state

    x = initial_state(plant.earth, plant.wind, pitch=z[0], body_rates_relative_to="ned", **start)
    cp = dataclasses.replace(params, throttle_trim=z[1], long_stick_trim=z[2])
    _, meas = evaluate(0.0, x, plant_input(), plant)
    u, _ = controller.command(cp, 0.0, meas, 0.0, _rates(controller.body_rates, cp, meas))
    lim = plant.vehicle.actuators.position_limit
    x = dataclasses.replace(x, deflection=jnp.clip(u.deflection_command, -lim, lim))
    xdot, _ = evaluate(0.0, x, u, plant)
    return jnp.concatenate([_vned_rate(plant.earth, 0.0, x, xdot), xdot.omega_BI_B]), x


_residual_and_state = jax.jit(trim_residual, static_argnums=0)
_residual_jacobian = jax.jit(jax.jacfwd(lambda c, p, pl, st, z: trim_residual(c, p, pl, st, z)[0], argnums=4),
                             static_argnums=0)


def trim_level(controller, params, plant, start: dict, z0, iterations: int = 40, tol: float = 1e-12):
    """Trim by Gauss-Newton on ``trim_residual`` (least squares over its 6 components,
    in SI; the 3 free variables act longitudinally, the lateral components are left to
    the symmetry). Compiled once per controller and shared between cases. Returns
    (z, the trimmed state, the residual)."""
    start = {k: jnp.asarray(v, dtype=float) for k, v in start.items()}
    z = jnp.asarray(z0, dtype=float)
    for _ in range(iterations):
        r, _ = _residual_and_state(controller, params, plant, start, z)
        dz = jnp.linalg.lstsq(_residual_jacobian(controller, params, plant, start, z), -r)[0]
        z = z + dz
        if float(jnp.max(jnp.abs(dz))) < tol:
            break
    r, x = _residual_and_state(controller, params, plant, start, z)
    return z, x, r


# ----------------------------------------------------------------------------- running a scenario

def setup(scenario, section: DavemlControllerSection | None = None):
    """(controller, params, plant params, initial state, trim) of a scenario with a
    ``[daveml_controller]`` section (or the given ``section``); ``trim`` is None or
    (pitch, throttle, stick, residual)."""
    from rlvsim.scenario import _initial_state_jit

    c = scenario.spec.daveml_controller if section is None else section
    if c is None:
        raise InputError(f"{scenario.source}: [daveml_controller]: missing; the scenario has no DAVE-ML controller")
    ctrl = DavemlAutopilot(file=c.file, body_rates=c.body_rates, sample_rate=float(c.sample_rate))
    _compiled(c.file)
    i = scenario.spec.initial
    plant = scenario.plant_params()
    earth, wind = scenario.earth(), scenario.wind()

    if i.velocity_ned is None or i.body_rates_relative_to != "ned":
        raise InputError(f"{scenario.source}: initial: a DAVE-ML controller's scenario gives velocity_ned and "
                         "body_rates_relative_to = \"ned\" (the trim holds them)")
    start = dict(latitude=i.latitude, longitude=i.longitude, altitude=i.altitude, roll=i.roll, yaw=i.yaw,
                 velocity_ned=i.velocity_ned, body_rates=i.body_rates, deflection=i.deflections)

    def build_state(pitch):
        return _initial_state_jit(earth, wind, pitch=pitch, body_rates_relative_to="ned", **start)

    model, _ = _compiled(c.file)
    z = jnp.array([i.pitch,
                   model.defaults.get("throttleTrim", 0.0) if c.throttle_trim is None else c.throttle_trim,
                   model.defaults.get("longStkTrim", 0.0) if c.long_stick_trim is None else c.long_stick_trim])
    dt = 1.0 / c.sample_rate

    def params_at(z, eas):
        return DavemlAutopilotParams(
            sas_on=jnp.asarray(float(c.stability_augmentation or c.autopilot)),
            autopilot_on=jnp.asarray(float(c.autopilot)),
            throttle_trim=jnp.asarray(z[1]), long_stick_trim=jnp.asarray(z[2]),
            airspeed=StepCommand(jnp.asarray(eas if c.airspeed_command is None else c.airspeed_command),
                                 jnp.asarray(c.airspeed_step), jnp.asarray(c.airspeed_step_time)),
            altitude=StepCommand(jnp.asarray(i.altitude if c.altitude_command is None else c.altitude_command),
                                 jnp.asarray(c.altitude_step), jnp.asarray(c.altitude_step_time)),
            course=StepCommand(jnp.asarray(i.yaw if c.course_command is None else c.course_command),
                               jnp.asarray(c.course_step), jnp.asarray(c.course_step_time)),
            track_offset=StepCommand(jnp.asarray(0.0), jnp.asarray(c.track_offset), jnp.asarray(c.track_offset_time)),
            dt=dt, earth=earth, cross_track_on=jnp.asarray(float(c.cross_track)),
            circumnavigator=jnp.asarray(1.0 if c.circumnavigator == "north_pole" else 0.0))

    trim = None
    x_guess = build_state(z[0])
    _, meas_guess = evaluate(0.0, x_guess, plant_input(), plant)
    # the start's equivalent airspeed: it does not depend on the pitch (V and altitude are held)
    params = params_at(z, float(meas_guess.true_airspeed * jnp.sqrt(meas_guess.density / 1.225)))
    if c.trim:
        # first with the controller off (no LQR feedback: robust from any pitch guess), then,
        # from there, in the case's mode (the autopilot's LQR saturates far from the trim)
        off = dataclasses.replace(params, sas_on=jnp.zeros(()), autopilot_on=jnp.zeros(()))
        z, x0, r = trim_level(ctrl, off, plant, start, z)
        if c.autopilot or c.stability_augmentation:
            z, x0, r = trim_level(ctrl, params, plant, start, z)
        trim = (float(z[0]), float(z[1]), float(z[2]), r)
    else:
        x0 = build_state(z[0])
    _, meas0 = evaluate(0.0, x0, plant_input(), plant)
    eas0 = float(meas0.true_airspeed * jnp.sqrt(meas0.density / 1.225))
    return ctrl, params_at(z, eas0), plant, x0, trim


#: output intervals per compiled chunk of a run (simulate_daveml)
CHUNK_BLOCKS = 100


def simulate_daveml(scenario):
    """Fly a scenario with its ``[daveml_controller]``; returns (SimulationResult, trim)."""
    import numpy as np

    from rlvsim.sim.engine import LoopSpec, run_loop
    from rlvsim.sim.result import SimulationResult, flight_dataset
    from rlvsim.sim.status import Status

    ctrl, params, plant, x0, trim = setup(scenario)
    s = scenario.spec.simulation
    dt_sample = params.dt
    substeps, save_every, n_blocks = dt_sample / s.step, s.output_interval / dt_sample, s.duration / s.output_interval
    for name, k in (("daveml_controller.sample_rate: the sample period must be a whole multiple of simulation.step",
                     substeps),
                    ("simulation.output_interval: must be a whole multiple of the controller's sample period",
                     save_every)):
        if abs(k - round(k)) > 1e-6 * max(1.0, k) or round(k) < 1:
            raise InputError(f"{scenario.source}: {name}")
    spec = LoopSpec(dt_sample=dt_sample, substeps=int(round(substeps)), n_blocks=int(round(n_blocks)),
                    save_every=int(round(save_every)))
    # run in chunks of CHUNK_BLOCKS output intervals: one compiled loop serves every
    # duration (the F-16 cases fly 20 to 180 s)
    chunk = LoopSpec(dt_sample=spec.dt_sample, substeps=spec.substeps, n_blocks=min(CHUNK_BLOCKS, spec.n_blocks),
                     save_every=spec.save_every)
    if spec.n_blocks % chunk.n_blocks:
        raise InputError(f"{scenario.source}: simulation.duration: must be a whole multiple of "
                         f"{chunk.n_blocks} output intervals")
    x, c, parts = x0, ctrl.init(params, None), []
    status_code, t_fail_all = 0, float("inf")
    for k in range(spec.n_blocks // chunk.n_blocks):
        t0 = k * chunk.n_blocks * chunk.save_every * dt_sample
        carry, recs = run_loop(plant, x, ctrl, params, c, chunk, t0=t0)
        last = k == spec.n_blocks // chunk.n_blocks - 1
        parts.append(recs if last else jax.tree_util.tree_map(lambda a: a[:-1], recs))
        x, c = carry.x, carry.c
        if int(carry.status) != 0:
            status_code, t_fail_all = int(carry.status), float(carry.t_fail)
            parts[-1] = recs
            break
    recs = jax.tree_util.tree_map(lambda *a: jnp.concatenate(a, axis=0), *parts)
    carry = carry._replace(status=jnp.asarray(status_code), t_fail=jnp.asarray(t_fail_all))
    t, meas, u, info, ok = recs
    status = Status(int(carry.status))
    t_fail = None if status == Status.COMPLETED else float(carry.t_fail)
    attrs = {"scenario": scenario.name, "vehicle": scenario.vehicle_name, "controller": ctrl.file,
             "earth_model": scenario.spec.earth.model, "status": status.name,
             "status_description": status.description, "integrator": "rk4", "step_s": s.step,
             "sample_rate_hz": 1.0 / dt_sample}
    if trim is not None:
        attrs.update(trim_pitch_deg=float(np.degrees(trim[0])), trim_throttle=trim[1], trim_long_stick=trim[2])
    if t_fail is not None:
        attrs["t_fail_s"] = t_fail
    ds = flight_dataset(np.asarray(t), meas, ok, attrs)
    keep = np.asarray(ok, dtype=bool)
    ds["throttle"] = (("time",), np.asarray(u.throttle)[keep], {"units": "1", "long_name": "throttle (PLA / 100)"})
    ds["deflection_command"] = (("time", "surface"), np.degrees(np.asarray(u.deflection_command)[keep]),
                                {"units": "deg", "long_name": "commanded deflection"})
    return SimulationResult(dataset=ds, status=status, t_fail=t_fail, scenario=scenario.name,
                            controller=ctrl.file), trim

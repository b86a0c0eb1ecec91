"""Scenario files: what to fly, where, and for how long (TOML, units on every number).

A scenario names a vehicle (shipped name or a path relative to the scenario file),
an Earth model, optional wind and atmosphere settings, the initial flight condition,
the simulation's steps, and optionally an open-loop deflection schedule. See
docs/scenarios.md for every key; ``rlvsim/scenarios/*.toml`` are examples.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from pydantic import field_validator, model_validator

from rlvsim.config import (check_file_reference, InputError, Q, QList, QVec, Strict, check_name, load_toml, resolve_reference,
                           resolve_shipped, shipped_names, validate, whole_multiple)
from rlvsim.control.reference import ReferenceProfile, ReferenceSection, reference_from_sine_command
from rlvsim.control.setup import (
    CafhcSection,
    CommandSection,
    ControllerSection,
    DisturbanceSection,
    MeasurementSection,
    PerturbationSection,
    perturbation_of,
)
from rlvsim.control.daveml_controller import DavemlControllerSection
from rlvsim.dynamics.initial import initial_state
from rlvsim.dynamics.rigid_body import PlantParams, PlantState
from rlvsim.environment import atmosphere as atm
from rlvsim.environment.earth import EarthModel, flat_earth, round_earth, wgs84
from rlvsim.environment.wind import WindProfile, calm, wind_profile
from rlvsim.vehicle.model import SURFACES, LinearAero, Vehicle, load_vehicle


class ScenarioInfo(Strict):
    name: str
    description: str = ""
    vehicle: str

    _name = field_validator("name")(check_name)

    _vehicle = field_validator("vehicle")(check_file_reference("vehicle"))


class EarthSection(Strict):
    model: Literal["flat", "round", "round_rotating", "wgs84"] = "flat"
    g0: Q("acceleration", gt=0, le=1000) = 9.80665
    radius: Q("length", gt=1e6, le=1e9) = 20902255.199 * 0.3048


class AtmosphereSection(Strict):
    model: Literal["us76"] = "us76"
    density_scale: Q("dimensionless", gt=0, le=1000) = 1.0


class WindSection(Strict):
    altitudes: QList("length")
    north: QList("velocity") = None
    east: QList("velocity") = None
    down: QList("velocity") = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.altitudes)
        for comp in ("north", "east", "down"):
            v = getattr(self, comp)
            if v is not None and len(v) != n:
                raise ValueError(f"wind.{comp}: one value per altitude is required ({n}), got {len(v)}")
        if any(b <= a for a, b in zip(self.altitudes, self.altitudes[1:])):
            raise ValueError("wind.altitudes: must be strictly increasing")
        return self


class InitialSection(Strict):
    latitude: Q("angle", ge=-math.pi / 2, le=math.pi / 2) = 0.0
    longitude: Q("angle", ge=-2 * math.pi, le=2 * math.pi) = 0.0
    altitude: Q("length", ge=atm.ALTITUDE_MIN_M, le=atm.ALTITUDE_MAX_M)
    roll: Q("angle", ge=-math.pi, le=math.pi) = 0.0
    pitch: Q("angle", ge=-math.pi / 2, le=math.pi / 2) = 0.0
    yaw: Q("angle", ge=-2 * math.pi, le=2 * math.pi) = 0.0
    velocity_ned: QVec("velocity", 3) = None
    airspeed: Q("velocity", ge=0) = None
    mach: Q("mach", ge=0, le=40) = None
    alpha: Q("angle", ge=-math.pi, le=math.pi) = 0.0
    beta: Q("angle", ge=-math.pi / 2, le=math.pi / 2) = 0.0
    body_rates: QVec("angular_rate", 3) = (0.0, 0.0, 0.0)
    body_rates_relative_to: Literal["inertial", "earth", "ned"] = "inertial"
    deflections: QVec("angle", 3) = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _one_velocity(self):
        given = [k for k in ("velocity_ned", "airspeed", "mach") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"initial: give one of velocity_ned, airspeed, mach (got {', '.join(given)})")
        return self


#: limits of one run: integration steps, and recorded samples (memory: about 1 kB each)
MAX_STEPS = 100_000_000
MAX_RECORDS = 1_000_000


class SimulationSection(Strict):
    duration: Q("time", gt=0, le=1e5)
    step: Q("time", ge=1e-6, le=1.0) = 0.001
    output_interval: Q("time", gt=0, le=1e5) = 0.01

    @model_validator(mode="after")
    def _multiples(self):
        if self.duration / self.step > MAX_STEPS:
            raise ValueError(f"simulation.step: {self.duration / self.step:.3g} steps of {self.step:g} s in "
                             f"{self.duration:g} s; allowed: at most {MAX_STEPS:g} steps per run")
        if self.duration / self.output_interval > MAX_RECORDS:
            raise ValueError(f"simulation.output_interval: {self.duration / self.output_interval:.3g} recorded "
                             f"samples; allowed: at most {MAX_RECORDS:g} per run (a longer interval)")
        for name, value in (("duration", self.duration), ("output_interval", self.output_interval)):
            k = value / self.step
            if not whole_multiple(k):
                raise ValueError(f"simulation.{name}: must be a whole multiple (>= 1) of simulation.step "
                                 f"({self.step:g} s), got {value:g} s")
        k = self.duration / self.output_interval
        if not whole_multiple(k):
            raise ValueError(f"simulation.duration: must be a whole multiple of simulation.output_interval "
                             f"({self.output_interval:g} s)")
        return self


class OpenLoopSection(Strict):
    interpolation: Literal["hold", "linear"] = "hold"
    times: QList("time", ge=0)
    aileron: QList("angle") = None
    elevator: QList("angle") = None
    rudder: QList("angle") = None
    #: a vehicle with propulsion: its throttle (0..1) at each time; default 0
    throttle: QList("dimensionless", ge=0, le=1) = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.times)
        for s in ("aileron", "elevator", "rudder", "throttle"):
            v = getattr(self, s)
            if v is not None and len(v) != n:
                raise ValueError(f"open_loop.{s}: one value per time is required ({n}), got {len(v)}")
        if any(b <= a for a, b in zip(self.times, self.times[1:])):
            raise ValueError("open_loop.times: must be strictly increasing")
        return self

    def table(self):
        n = len(self.times)
        cols = [getattr(self, s) or (0.0,) * n for s in ("aileron", "elevator", "rudder")]
        return jnp.asarray(self.times), jnp.asarray(list(zip(*cols)), dtype=float)

    def throttle_table(self):
        """The throttle at each time (0 where the section gives none)."""
        return jnp.asarray(self.throttle or (0.0,) * len(self.times), dtype=float)


def _aero_factors_section():
    """``[plant.aero_factors]``: one optional factor per aerodynamic derivative of the vehicle."""
    from pydantic import create_model

    from rlvsim.vehicle.model import AERO_COEFFICIENTS

    fields = {name: (Q("dimensionless", ge=-10, le=10), None) for name in AERO_COEFFICIENTS}
    return create_model("AeroFactorsSection", __base__=Strict, **fields)


AeroFactorsSection = _aero_factors_section()


class PlantActuatorsSection(Strict):
    """Actuators of the plant that differ from the vehicle file's (the controllers model
    none): per surface (aileron, elevator, rudder)."""

    time_constant: QVec("time", 3, ge=0, le=10) = None
    rate_limit: QVec("angular_rate", 3, gt=0) = None
    position_limit: QVec("angle", 3, gt=0, le=math.pi / 2) = None


class PlantSection(Strict):
    """How the flown plant differs from the vehicle file, which stays the controllers'
    nominal model: ``aero_factors`` multiply the plant's derivatives (``Cm_alpha = 1.5``
    flies 1.5 Cm_alpha); ``actuators`` replace the plant's actuator lag and limits."""

    aero_factors: AeroFactorsSection = None
    actuators: PlantActuatorsSection = None


class ScenarioFile(Strict):
    scenario: ScenarioInfo
    earth: EarthSection = EarthSection()
    atmosphere: AtmosphereSection = AtmosphereSection()
    wind: WindSection | None = None
    initial: InitialSection
    simulation: SimulationSection
    open_loop: OpenLoopSection | None = None
    controller: ControllerSection = ControllerSection()
    command: CommandSection = CommandSection()
    perturbation: PerturbationSection | None = None
    disturbance: DisturbanceSection | None = None
    measurement: MeasurementSection | None = None
    cafhc: CafhcSection | None = None
    plant: PlantSection | None = None
    #: a DAVE-ML controller (rlvsim.control.daveml_controller), as the F-16 check cases fly
    daveml_controller: DavemlControllerSection | None = None
    #: the attitude reference handed to every controller (control/reference.py); absent:
    #: the sines of ``[command.*]``
    reference: ReferenceSection | None = None
    #: ``[controllers.<name>]``: each controller's own parameters (validated by that controller)
    controllers: dict[str, dict] | None = None

    @model_validator(mode="after")
    def _one_reference(self):
        if self.reference is not None and "command" in self.model_fields_set:
            raise ValueError("reference: give the attitude reference either as [reference] or as [command.*], "
                             "not both")
        return self

    @model_validator(mode="after")
    def _closed_loop_timing(self):
        """The controller's sample period fits the step and the output interval (closed loop only)."""
        if self.cafhc is None and not self.controllers:
            return self
        s, dt = self.simulation, 1.0 / self.controller.sample_rate
        for field, k, what in (("controller.sample_rate", dt / s.step,
                                "the sample period must be a whole multiple of simulation.step"),
                               ("simulation.output_interval", s.output_interval / dt,
                                "must be a whole multiple of the controller's sample period")):
            if not whole_multiple(k):
                raise ValueError(f"{field}: {what} (sample period {dt:g} s, step {s.step:g} s, output interval "
                                 f"{s.output_interval:g} s)")
        m = self.measurement
        if m is not None and m.delay > 0:
            k = m.delay / dt
            if not whole_multiple(k):
                raise ValueError(f"measurement.delay: {m.delay:g} s; allowed: a whole number of controller "
                                 f"samples ({dt:g} s)")
        return self


class Scenario:
    """A validated scenario with its vehicle loaded; builds the engine's inputs."""

    def __init__(self, spec: ScenarioFile, base_dir: Path | None = None, source: str = "scenario"):
        self.spec = spec
        self.source = source
        self.base_dir = base_dir
        self.vehicle: Vehicle = _load_vehicle_for(spec.scenario.vehicle, base_dir, source)
        self.vehicle_name = Path(spec.scenario.vehicle).stem
        taus = [("the vehicle", np.asarray(self.vehicle.actuators.time_constant))]
        if spec.plant is not None and spec.plant.actuators is not None and spec.plant.actuators.time_constant:
            taus.append(("plant.actuators", np.asarray(spec.plant.actuators.time_constant)))
        step = spec.simulation.step
        for whose, tau in taus:
            for i, t in enumerate(tau):
                if 0.0 < t < step / 2:
                    raise InputError.at(source, "simulation.step", f"{step:g} s is too long for the {SURFACES[i]} "
                                        f"actuator's time constant {t:g} s of {whose}; allowed: a step <= 2 x "
                                        "each non-zero actuator time constant (a stable RK4 step)")

    @property
    def name(self) -> str:
        return self.spec.scenario.name

    def earth(self) -> EarthModel:
        e, i = self.spec.earth, self.spec.initial
        if e.model == "flat":
            return flat_earth(g0=e.g0, origin_latitude=i.latitude, origin_longitude=i.longitude)
        if e.model in ("round", "round_rotating"):
            return round_earth(rotating=e.model == "round_rotating", radius=e.radius)
        return wgs84()

    def wind(self) -> WindProfile:
        w = self.spec.wind
        if w is None:
            return calm()
        n = len(w.altitudes)
        cols = [getattr(w, c) or (0.0,) * n for c in ("north", "east", "down")]
        return wind_profile(w.altitudes, list(zip(*cols)))

    def plant_params(self, perturbed: bool = True) -> PlantParams:
        """The plant: the nominal vehicle, with the scenario's uncertainty and disturbance
        when ``perturbed`` (docs/paper-notes.md)."""
        vehicle = self.vehicle
        pert = self.spec.perturbation if perturbed else None
        linear = isinstance(vehicle.aero, LinearAero)
        if perturbed and not linear and self.spec.plant is not None and self.spec.plant.aero_factors is not None:
            raise InputError.at(self.source, "plant.aero_factors", f"factors on linear derivatives, but vehicle "
                                f"{self.vehicle_name!r} has table aerodynamics; allowed: a vehicle with [aerodynamics] "
                                "derivatives (or scale the tables in the vehicle's file)")
        if not linear and pert is not None and pert.mode == "aero_scale":
            raise InputError.at(self.source, "perturbation.mode", f"'aero_scale' scales linear derivatives, but "
                                f"vehicle {self.vehicle_name!r} has table aerodynamics; allowed: the other modes")
        if perturbed and self.spec.plant is not None:
            vehicle = mismatched_vehicle(vehicle, self.spec.plant)
        if pert is not None and pert.mode == "aero_scale":
            vehicle = scaled_moment_aero(vehicle, pert.f_scale, pert.g_scale)
        return PlantParams(earth=self.earth(), wind=self.wind(), vehicle=vehicle,
                           density_scale=self.spec.atmosphere.density_scale,
                           perturbation=perturbation_of(pert, self.spec.disturbance) if perturbed else None)

    def reference_params(self) -> ReferenceProfile:
        """The attitude reference: ``[reference]``, else the sines of ``[command.*]``."""
        if self.spec.reference is not None:
            return self.spec.reference.params()
        return reference_from_sine_command(self.spec.command.params())

    @property
    def has_reference(self) -> bool:
        """Whether the file states an attitude reference (``[reference]`` or ``[command.*]``)."""
        return self.spec.reference is not None or "command" in self.spec.model_fields_set

    def initial_state(self) -> PlantState:
        i = self.spec.initial
        return _initial_state_jit(
            self.earth(), self.wind(), latitude=i.latitude, longitude=i.longitude, altitude=i.altitude,
            roll=i.roll, pitch=i.pitch, yaw=i.yaw, velocity_ned=i.velocity_ned, airspeed=i.airspeed,
            mach=i.mach, alpha=i.alpha, beta=i.beta, body_rates=i.body_rates,
            body_rates_relative_to=i.body_rates_relative_to, deflection=i.deflections)


# one compiled program instead of a hundred eager operations (each compiled on its own)
_initial_state_jit = jax.jit(initial_state, static_argnames=("body_rates_relative_to",))


def mismatched_vehicle(vehicle: Vehicle, plant: PlantSection) -> Vehicle:
    """The vehicle that the plant flies: ``plant.aero_factors`` applied to its
    derivatives and ``plant.actuators`` replacing its actuators' lag and limits."""
    from rlvsim._pytree import replace

    if plant.aero_factors is not None:
        a = vehicle.aero
        factors = {k: f for k, f in plant.aero_factors.model_dump().items() if f is not None}
        vehicle = replace(vehicle, aero=replace(a, **{k: getattr(a, k) * f for k, f in factors.items()}))
    if plant.actuators is not None:
        act = vehicle.actuators
        changes = {k: jnp.asarray(v) for k, v in plant.actuators.model_dump().items() if v is not None}
        vehicle = replace(vehicle, actuators=replace(act, **changes))
    return vehicle


def scaled_moment_aero(vehicle: Vehicle, f_scale, g_scale) -> Vehicle:
    """The plant's vehicle with moment derivatives scaled: control-free ones of the roll,
    pitch, yaw moments by ``1 + f_scale[i]``, control derivatives by ``1 + g_scale[i]``."""
    from rlvsim._pytree import replace

    a = vehicle.aero
    changes = {}
    for i, prefix in enumerate(("Cl_", "Cm", "Cn_")):
        for name in ("Cl_beta", "Cl_p", "Cl_r", "Cm0", "Cm_alpha", "Cm_beta", "Cm_q", "Cn_beta", "Cn_p", "Cn_r"):
            if name.startswith(prefix):
                changes[name] = getattr(a, name) * (1.0 + f_scale[i])
        for name in ("Cl_da", "Cl_dr", "Cm_de", "Cn_da", "Cn_dr"):
            if name.startswith(prefix):
                changes[name] = getattr(a, name) * (1.0 + g_scale[i])
    return replace(vehicle, aero=replace(a, **changes))


def _load_vehicle_for(name: str, base_dir: Path | None, source: str = "scenario") -> Vehicle:
    """The scenario's vehicle: a shipped name, or a path relative to the scenario's folder only."""
    return load_vehicle(resolve_reference(name, base_dir, ("vehicle/data",), "vehicle", source, "scenario.vehicle"))


def shipped_scenarios() -> list[str]:
    return shipped_names("scenarios")


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    return resolve_shipped(name_or_path, ("scenarios", "verify/cases"), "scenario")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by shipped name (``case1``) or from a TOML path."""
    path = resolve_scenario_path(name_or_path)
    return scenario_from_dict(load_toml(path), base_dir=path.parent, source=str(path))


def scenario_from_dict(data: dict, base_dir: Path | None = None, source: str = "scenario") -> Scenario:
    return Scenario(validate(ScenarioFile, data, source), base_dir=base_dir, source=source)

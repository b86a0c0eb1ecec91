"""Scenarios: what to fly, where, and for how long; the engine's inputs built from the file.

A scenario names a vehicle (shipped name or a path relative to the scenario file),
an Earth model, optional wind and atmosphere settings, the initial flight condition,
the simulation's steps, and optionally an open-loop deflection schedule. The schema is
``rlvsim.scenario.schema``; this module loads a file (``load_scenario``) and builds the
plant, the initial state, the reference, the sensor and the perturbation from it. See
docs/scenarios.md for every key; ``rlvsim/scenarios/*.toml`` are examples.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from pydantic import ValidationError

from rlvsim.config import InputError, load_toml, resolve_reference, resolve_shipped, shipped_names, validate
from rlvsim.control.reference import ReferenceProfile, reference_from_sine_command
from rlvsim.dynamics.initial import InitialConditions, initial_state
from rlvsim.dynamics.rigid_body import AttitudeChannelPerturbation, PlantParams, PlantState
from rlvsim.dynamics.sensors import Sensor, SensorParams
from rlvsim.environment.earth import EarthModel, flat_earth, round_earth, wgs84
from rlvsim.environment.wind import WindProfile, calm, wind_profile
from rlvsim.scenario.schema import (  # noqa: F401
    ALIASES,
    MAX_RECORDS,
    MAX_STEPS,
    DisturbanceSection,
    MeasurementSection,
    PerturbationSection,
    ScenarioFile,
)
from rlvsim.vehicle.model import SURFACES, LinearAero, Vehicle, load_vehicle
from rlvsim.vehicle.variants import mismatched_vehicle, scaled_moment_aero


class Scenario:
    """A validated scenario with its vehicle loaded; builds the engine's inputs."""

    #: where a ``[realism]`` table given to ``with_realism`` came from (file, field): build-time
    #: problems are reported there; absent: the scenario's own ``[realism]``
    realism_origin: tuple[str, str]

    def __init__(
        self, spec: ScenarioFile, base_dir: Path | None = None, source: str = "scenario", aliased: dict | None = None
    ):
        self.spec = spec
        #: controller name -> the ``ALIASES`` section the file gave its parameters in
        self.aliased = dict(aliased or {})
        self.source = source
        self.base_dir = base_dir
        self.vehicle: Vehicle = _load_vehicle_for(spec.scenario.vehicle, base_dir, source)
        self.vehicle_name = Path(spec.scenario.vehicle).stem
        taus = [("the vehicle", np.asarray(self.vehicle.actuators.time_constant))]
        if spec.plant is not None and spec.plant.actuators is not None and spec.plant.actuators.time_constant:
            taus.append(("plant.actuators", np.asarray(spec.plant.actuators.time_constant)))
        if spec.realism is not None and getattr(spec.realism, "actuator", None) is not None:
            taus = []  # second-order actuators replace the time constants (their own step check: realism.actuator)
        step = spec.simulation.step
        for whose, tau in taus:
            for i, t in enumerate(tau):
                if 0.0 < t < step / 2:
                    raise InputError.at(
                        source,
                        "simulation.step",
                        f"{step:g} s is too long for the {SURFACES[i]} "
                        f"actuator's time constant {t:g} s of {whose}; allowed: a step <= 2 x "
                        "each non-zero actuator time constant (a stable RK4 step)",
                    )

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
        return wind_profile(w.altitudes, list(zip(*cols, strict=True)))

    def plant_params(self, perturbed: bool = True) -> PlantParams:
        """The plant: the nominal vehicle, with the scenario's uncertainty and disturbance
        when ``perturbed`` (docs/paper-notes.md)."""
        vehicle = self.vehicle
        pert = self.spec.perturbation if perturbed else None
        linear = isinstance(vehicle.aero, LinearAero)
        if perturbed and not linear and self.spec.plant is not None and self.spec.plant.aero_factors is not None:
            raise InputError.at(
                self.source,
                "plant.aero_factors",
                f"factors on linear derivatives, but vehicle "
                f"{self.vehicle_name!r} has table aerodynamics; allowed: a vehicle with [aerodynamics] "
                "derivatives (or scale the tables in the vehicle's file)",
            )
        if not linear and pert is not None and pert.mode == "aero_scale":
            raise InputError.at(
                self.source,
                "perturbation.mode",
                f"'aero_scale' scales linear derivatives, but "
                f"vehicle {self.vehicle_name!r} has table aerodynamics; allowed: the other modes",
            )
        if perturbed and self.spec.plant is not None:
            plant = self.spec.plant
            factors: dict[str, Any] = (
                {} if plant.aero_factors is None else plant.aero_factors.model_dump(exclude_none=True)
            )
            actuators = {} if plant.actuators is None else plant.actuators.model_dump(exclude_none=True)
            vehicle = mismatched_vehicle(vehicle, factors, actuators)
        if pert is not None and pert.mode == "aero_scale":
            vehicle = scaled_moment_aero(vehicle, pert.f_scale, pert.g_scale)
        return PlantParams(
            earth=self.earth(),
            wind=self.wind(),
            vehicle=vehicle,
            density_scale=self.spec.atmosphere.density_scale,
            aerodynamic_rates=self.spec.simulation.aerodynamic_rates,
            perturbation=perturbation_of(pert, self.spec.disturbance) if perturbed else None,
        )

    def reference_params(self) -> ReferenceProfile:
        """The attitude reference: ``[reference]``, else the sines of ``[command.*]``."""
        if self.spec.reference is not None:
            return self.spec.reference.params()
        return reference_from_sine_command(self.spec.command.params())

    @property
    def has_reference(self) -> bool:
        """Whether the file states an attitude reference (``[reference]`` or ``[command.*]``)."""
        return self.spec.reference is not None or "command" in self.spec.model_fields_set

    def initial_conditions(self) -> InitialConditions:
        """The ``[initial]`` section as the engine's ``InitialConditions`` (SI)."""
        i = self.spec.initial
        if i.mach is not None:
            kind, speed = "mach", i.mach
        elif i.airspeed is not None:
            kind, speed = "airspeed", i.airspeed
        elif i.velocity_ned is not None:
            kind, speed = "velocity_ned", 0.0
        else:
            kind, speed = "rest", 0.0
        f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
        return InitialConditions(
            latitude=f(i.latitude),
            longitude=f(i.longitude),
            altitude=f(i.altitude),
            roll=f(i.roll),
            pitch=f(i.pitch),
            yaw=f(i.yaw),
            speed=f(speed),
            velocity_ned=f(i.velocity_ned if i.velocity_ned is not None else (0.0, 0.0, 0.0)),
            alpha=f(i.alpha),
            beta=f(i.beta),
            body_rates=f(i.body_rates),
            deflection=f(i.deflections),
            speed_kind=kind,
            body_rates_relative_to=i.body_rates_relative_to,
        )

    def sensor(self, dt_sample: float):
        """``(Sensor, SensorParams)`` of ``[measurement]`` at the controller's sample period,
        or ``(None, None)`` for an ideal measurement."""
        return sensor_of(self.spec.measurement, dt_sample, self.source)

    def realism(self, dt_sample: float, plant: PlantParams, t0: float = 0.0):
        """``(plant, Chain, ChainParams)``: the non-ideal components of ``[realism]`` and
        ``[measurement]`` at the controller's sample period, and ``plant`` with the
        plant-stage ones applied (second-order actuators, faults); ``(plant, None, None)``
        for an ideal flight (``rlvsim.realism``)."""
        from rlvsim.dynamics.rigid_body import evaluate, plant_input
        from rlvsim.realism import RealismContext, build_chain
        from rlvsim.realism._measurement import measurement_part

        r = self.spec.realism
        m = self.spec.measurement
        extra = measurement_part(*self.sensor(dt_sample))
        if r is None and not extra:
            return plant, None, None
        sections: dict[str, Any] = (
            {} if r is None else {k: getattr(r, k) for k in type(r).model_fields if k not in ("seed", "off")}
        )
        seed = r.seed if r is not None and r.seed is not None else (m.seed if m is not None else 0)
        out0 = evaluate(t0, self.initial_state(), plant_input(), plant)[1]
        ctx = RealismContext(
            dt_sample=float(dt_sample),
            plant=plant,
            initial_outputs=out0,
            t0=t0,
            step=float(self.spec.simulation.step),
            source=self.source,
        )
        origin, where = getattr(self, "realism_origin", (self.source, "realism"))
        try:
            chain, params = build_chain(sections, ctx, extra=extra, seed=seed, off=() if r is None else tuple(r.off))
        except InputError as exc:
            if not exc.problems:
                raise
            from rlvsim.config import _format

            moved = [(where + f[len("realism") :] if f.startswith("realism") else f, t) for f, t in exc.problems]
            raise InputError(
                _format(origin, moved) if len(moved) > 1 else f"{origin}: {moved[0][0]}: {moved[0][1]}",
                source=origin,
                problems=moved,
            ) from None
        except ValueError as exc:
            raise InputError(f"{origin}: {where}: {exc}") from None
        if chain is None:
            return plant, None, None
        return chain.configure(params, plant), chain, params

    def controller_section(self, name: str):
        """``(table, key path)`` of ``[controllers.<name>]`` (or the alias the file used for
        it, ``[cafhc]``), or None."""
        table = (self.spec.controllers or {}).get(name)
        if table is None:
            return None
        return table, self.aliased.get(name, f"controllers.{name}")

    def with_duration(self, duration: float) -> Scenario:
        """The scenario with ``simulation.duration`` replaced (s), validated again: the
        duration's multiples of the step and the output interval and the run's size (the
        closed loop's timing is checked when a controller is prepared: ``sim.prepare``)."""
        from rlvsim.scenario.schema import SimulationSection

        sim = self.spec.simulation
        s = lambda v: {"value": float(v), "unit": "s"}  # noqa: E731
        new_sim = validate(
            SimulationSection,
            {
                "duration": s(duration),
                "step": s(sim.step),
                "output_interval": s(sim.output_interval),
                "aerodynamic_rates": sim.aerodynamic_rates,
                "precision": sim.precision,
            },
            self.source,
        )
        spec = self.spec.model_copy(update={"simulation": new_sim})
        return Scenario(spec, base_dir=self.base_dir, source=self.source, aliased=self.aliased)

    def with_precision(self, precision: str) -> Scenario:
        """The scenario flown in ``precision`` (``float64`` or ``float32``:
        ``simulation.precision``)."""
        from rlvsim.scenario.schema import PRECISIONS, float32_refusal

        if precision not in PRECISIONS:
            raise InputError(f"{self.source}: --precision {precision!r}; allowed: {', '.join(PRECISIONS)}")
        problem = float32_refusal(self.spec.earth.model) if precision == "float32" else None
        if problem:
            raise InputError(f"{self.source}: {problem}")
        new_sim = self.spec.simulation.model_copy(update={"precision": precision})
        spec = self.spec.model_copy(update={"simulation": new_sim})
        return Scenario(spec, base_dir=self.base_dir, source=self.source, aliased=self.aliased)

    def with_realism(self, realism: dict | None, source: str | None = None, field: str = "realism") -> Scenario:
        """The scenario with its ``[realism]`` replaced by ``realism`` (a TOML table of
        component sections and ``seed``; None or empty: every component off), validated
        as a file's would be; a problem is reported against ``source`` and ``field`` (a
        suite's level, a campaign's section)."""
        from rlvsim.config import _format, validation_problems
        from rlvsim.scenario.schema import RealismSection

        section = None
        src = source or self.source
        if realism:
            if not isinstance(realism, dict):
                raise InputError.at(src, field, "must be a table of component sections")
            try:
                section = RealismSection.model_validate(realism)
            except ValidationError as err:
                problems = [(f"{field}.{f}" if f else field, t) for f, t in validation_problems(err, RealismSection)]
                raise InputError(_format(src, problems), source=src, problems=problems) from None
        spec = self.spec.model_copy(update={"realism": section})
        new = Scenario(spec, base_dir=self.base_dir, source=self.source, aliased=self.aliased)
        new.realism_origin = (src, field)  # where the table came from: build-time problems are reported there
        return new

    def initial_state(self) -> PlantState:
        i = self.spec.initial
        return _initial_state_jit(
            self.earth(),
            self.wind(),
            latitude=i.latitude,
            longitude=i.longitude,
            altitude=i.altitude,
            roll=i.roll,
            pitch=i.pitch,
            yaw=i.yaw,
            velocity_ned=i.velocity_ned,
            airspeed=i.airspeed,
            mach=i.mach,
            alpha=i.alpha,
            beta=i.beta,
            body_rates=i.body_rates,
            body_rates_relative_to=i.body_rates_relative_to,
            deflection=i.deflections,
        )


# one compiled program instead of a hundred eager operations (each compiled on its own)
_initial_state_jit = jax.jit(initial_state, static_argnames=("body_rates_relative_to",))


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
    """Validate a scenario's data (as read from TOML). An ``ALIASES`` section (``[cafhc]``)
    becomes its controller's ``[controllers.<name>]``; messages name it as the file does."""
    data = dict(data)
    aliased = {}
    for key, name in ALIASES.items():
        if key in data:
            controllers = dict(data.get("controllers") or {})
            if name in controllers:
                raise InputError.at(
                    source, key, f"[{key}] and [controllers.{name}] both give {name}'s parameters; allowed: one of them"
                )
            controllers[name] = data.pop(key)
            data["controllers"] = controllers
            aliased[name] = key
    problems = []
    spec = None
    try:
        spec = validate(ScenarioFile, data, source)
    except InputError as exc:
        if not exc.problems:
            raise
        problems += exc.problems
    problems += _controller_section_problems(data.get("controllers"), aliased)
    if problems:
        from rlvsim.config import _format

        raise InputError(_format(source, problems), source=source, problems=problems)
    assert spec is not None  # validated: no problems
    return Scenario(spec, base_dir=base_dir, source=source, aliased=aliased)


def _controller_section_problems(controllers, aliased: dict) -> list[tuple[str, str]]:
    """The problems of each ``[controllers.<name>]`` table of a registered controller,
    validated against its ``Parameters`` when the file loads (the schema names no
    controller: the registry knows them), each field named as the file wrote it."""
    from rlvsim.config import validation_problems
    from rlvsim.control.registry import controllers as registered

    if not isinstance(controllers, dict):
        return []
    known = registered()
    problems = []
    for name, table in controllers.items():
        model = getattr(known.get(name), "Parameters", None)
        if model is None or not isinstance(table, dict):
            continue
        prefix = aliased.get(name, f"controllers.{name}")
        try:
            model.model_validate(table)
        except ValidationError as err:
            problems += [(f"{prefix}.{f}" if f else prefix, t) for f, t in validation_problems(err, model)]
    return problems


def perturbation_of(pert: PerturbationSection | None, dist: DisturbanceSection | None):
    """The plant's attitude-channel perturbation, or None when there is none."""
    scale = pert if pert is not None and pert.mode == "attitude_channel" else None
    d = dist if dist is not None and dist.enabled else None
    if scale is None and d is None:
        return None
    z = jnp.zeros(3)
    return AttitudeChannelPerturbation(
        f_scale=jnp.asarray(scale.f_scale) if scale is not None else z,
        g_scale=jnp.asarray(scale.g_scale) if scale is not None else z,
        d_bias=jnp.asarray(d.bias) if d is not None else z,
        d_amplitude=jnp.asarray(d.amplitude) if d is not None else z,
        d_frequency=jnp.asarray(d.frequency) if d is not None else z,
    )


def sensor_of(m: MeasurementSection | None, dt_sample: float, source: str = "scenario"):
    """``(Sensor, SensorParams)`` of a ``[measurement]`` section, or ``(None, None)``."""
    if m is None or (not any(m.attitude_noise_std) and not any(m.rate_noise_std) and m.delay == 0):
        return None, None
    k = m.delay / dt_sample
    if abs(k - round(k)) > 1e-6:
        raise InputError.at(
            source,
            "measurement.delay",
            f"{m.delay:g} s; allowed: a whole number of controller samples ({dt_sample:g} s)",
        )
    return Sensor(delay_samples=int(round(k))), SensorParams(
        attitude_noise_std=jnp.asarray(m.attitude_noise_std),
        rate_noise_std=jnp.asarray(m.rate_noise_std),
        seed=jnp.asarray(m.seed),
    )

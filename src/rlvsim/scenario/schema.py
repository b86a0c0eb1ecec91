"""The scenario file's schema: every section, validated with pydantic (a unit on every number).

``ScenarioFile`` is the whole file; docs/scenarios.md lists every key. The schema names no
controller: each controller's parameters are ``[controllers.<name>]``, validated by that
controller's ``Parameters`` when it is flown. ``ALIASES`` is the one table of other
section names a file may use for them (the paper's files write ``[cafhc]``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Any, Literal

import jax.numpy as jnp
from pydantic import Field, field_validator, model_validator

from rlvsim.config import (  # noqa: F401
    InputError,
    Q,
    QList,
    QVec,
    Strict,
    check_file_reference,
    check_name,
    quantity,
    quantity_list,
    quantity_vec,
    whole_multiple,
)
from rlvsim.control.reference import ReferenceSection
from rlvsim.control.tracking import SineCommand
from rlvsim.environment import atmosphere as atm

#: top-level section of a scenario file -> the controller whose ``[controllers.<name>]``
#: it stands for (the paper's scenario files give CAFHC's gains as ``[cafhc]``)
ALIASES = {"cafhc": "cafhc"}


class ControllerSection(Strict):
    sample_rate: Annotated[float, quantity("frequency", gt=0, le=1e6)] = 1000.0


class ChannelCommand(Strict):
    offset: Annotated[float, quantity("angle")] = 0.0
    amplitude: Annotated[float, quantity("angle", ge=0)] = 0.0
    frequency: Annotated[float, quantity("angular_rate", ge=0)] = 0.0
    phase: Annotated[float, quantity("angle")] = 0.0


class CommandSection(Strict):
    roll: ChannelCommand = ChannelCommand()
    pitch: ChannelCommand = ChannelCommand()
    yaw: ChannelCommand = ChannelCommand()

    def params(self) -> SineCommand:
        chans = (self.roll, self.pitch, self.yaw)
        return SineCommand(
            *(jnp.array([getattr(c, k) for c in chans]) for k in ("offset", "amplitude", "frequency", "phase"))
        )


class PerturbationSection(Strict):
    """Delta f = f_scale f, Delta g = g_scale g (NOTES.md item 8; docs/paper-notes.md)."""

    mode: Literal["attitude_channel", "aero_scale", "none"] = "attitude_channel"
    f_scale: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=-0.9, le=10)] = (0.2, 0.2, 0.2)
    g_scale: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=-0.9, le=10)] = (0.2, 0.2, 0.2)


class DisturbanceSection(Strict):
    """d_i(t) = bias_i + amplitude_i sin(frequency_i t), added to the Euler-angle accelerations."""

    enabled: bool = True
    bias: Annotated[tuple[float, ...], quantity_vec("angular_acceleration", 3)] = (0.0, 0.0, 0.0)
    amplitude: Annotated[tuple[float, ...], quantity_vec("angular_acceleration", 3)] = (0.0, 0.0, 0.0)
    frequency: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3, ge=0)] = (0.0, 0.0, 0.0)


class MeasurementSection(Strict):
    attitude_noise_std: Annotated[tuple[float, ...], quantity_vec("angle", 3, ge=0)] = (0.0, 0.0, 0.0)
    rate_noise_std: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3, ge=0)] = (0.0, 0.0, 0.0)
    delay: Annotated[float, quantity("time", ge=0, le=1.0)] = 0.0
    seed: int = Field(default=0, ge=0, le=2**63 - 1)  # a JAX PRNG key of a 64-bit seed


class ScenarioInfo(Strict):
    name: str
    description: str = ""
    vehicle: str

    _name = field_validator("name")(check_name)

    _vehicle = field_validator("vehicle")(check_file_reference("vehicle"))


class EarthSection(Strict):
    model: Literal["flat", "round", "round_rotating", "wgs84"] = "flat"
    g0: Annotated[float, quantity("acceleration", gt=0, le=1000)] = 9.80665
    radius: Annotated[float, quantity("length", gt=1e6, le=1e9)] = 20902255.199 * 0.3048


class AtmosphereSection(Strict):
    model: Literal["us76"] = "us76"
    density_scale: Annotated[float, quantity("dimensionless", gt=0, le=1000)] = 1.0


class WindSection(Strict):
    altitudes: Annotated[tuple[float, ...], quantity_list("length")]
    north: Annotated[tuple[float, ...] | None, quantity_list("velocity")] = None
    east: Annotated[tuple[float, ...] | None, quantity_list("velocity")] = None
    down: Annotated[tuple[float, ...] | None, quantity_list("velocity")] = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.altitudes)
        for comp in ("north", "east", "down"):
            v = getattr(self, comp)
            if v is not None and len(v) != n:
                raise ValueError(f"wind.{comp}: one value per altitude is required ({n}), got {len(v)}")
        if any(b <= a for a, b in zip(self.altitudes, self.altitudes[1:], strict=False)):
            raise ValueError("wind.altitudes: must be strictly increasing")
        return self


class InitialSection(Strict):
    latitude: Annotated[float, quantity("angle", ge=-math.pi / 2, le=math.pi / 2)] = 0.0
    longitude: Annotated[float, quantity("angle", ge=-2 * math.pi, le=2 * math.pi)] = 0.0
    altitude: Annotated[float, quantity("length", ge=atm.ALTITUDE_MIN_M, le=atm.ALTITUDE_MAX_M)]
    roll: Annotated[float, quantity("angle", ge=-math.pi, le=math.pi)] = 0.0
    pitch: Annotated[float, quantity("angle", ge=-math.pi / 2, le=math.pi / 2)] = 0.0
    yaw: Annotated[float, quantity("angle", ge=-2 * math.pi, le=2 * math.pi)] = 0.0
    velocity_ned: Annotated[tuple[float, ...] | None, quantity_vec("velocity", 3)] = None
    airspeed: Annotated[float | None, quantity("velocity", ge=0)] = None
    mach: Annotated[float | None, quantity("mach", ge=0, le=40)] = None
    alpha: Annotated[float, quantity("angle", ge=-math.pi, le=math.pi)] = 0.0
    beta: Annotated[float, quantity("angle", ge=-math.pi / 2, le=math.pi / 2)] = 0.0
    body_rates: Annotated[tuple[float, ...], quantity_vec("angular_rate", 3)] = (0.0, 0.0, 0.0)
    body_rates_relative_to: Literal["inertial", "earth", "ned"] = "inertial"
    deflections: Annotated[tuple[float, ...], quantity_vec("angle", 3)] = (0.0, 0.0, 0.0)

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
    duration: Annotated[float, quantity("time", gt=0, le=1e5)]
    step: Annotated[float, quantity("time", ge=1e-6, le=1.0)] = 0.001
    output_interval: Annotated[float, quantity("time", gt=0, le=1e5)] = 0.01
    #: the body rates the aerodynamic model is fed: relative to the air mass (physical; the
    #: damping derivatives act on the motion relative to the air) or relative to local NED
    #: (the convention of NASA's check-case tools; docs/verification.md, case 15)
    aerodynamic_rates: Literal["air_mass", "ned"] = "air_mass"
    #: the arithmetic of the flight: float64, or float32 (``rlvsim.sim.precision``; its
    #: accuracy against float64 in docs/precision.md)
    precision: Literal["float64", "float32"] = "float64"

    @model_validator(mode="after")
    def _multiples(self):
        if self.duration / self.step > MAX_STEPS:
            raise ValueError(
                f"simulation.step: {self.duration / self.step:.3g} steps of {self.step:g} s in "
                f"{self.duration:g} s; allowed: at most {MAX_STEPS:g} steps per run"
            )
        if self.duration / self.output_interval > MAX_RECORDS:
            raise ValueError(
                f"simulation.output_interval: {self.duration / self.output_interval:.3g} recorded "
                f"samples; allowed: at most {MAX_RECORDS:g} per run (a longer interval)"
            )
        for name, value in (("duration", self.duration), ("output_interval", self.output_interval)):
            k = value / self.step
            if not whole_multiple(k):
                raise ValueError(
                    f"simulation.{name}: must be a whole multiple (>= 1) of simulation.step "
                    f"({self.step:g} s), got {value:g} s"
                )
        k = self.duration / self.output_interval
        if not whole_multiple(k):
            raise ValueError(
                f"simulation.duration: must be a whole multiple of simulation.output_interval "
                f"({self.output_interval:g} s)"
            )
        return self


class OpenLoopSection(Strict):
    interpolation: Literal["hold", "linear"] = "hold"
    times: Annotated[tuple[float, ...], quantity_list("time", ge=0)]
    aileron: Annotated[tuple[float, ...] | None, quantity_list("angle")] = None
    elevator: Annotated[tuple[float, ...] | None, quantity_list("angle")] = None
    rudder: Annotated[tuple[float, ...] | None, quantity_list("angle")] = None
    #: a vehicle with propulsion: its throttle (0..1) at each time; default 0
    throttle: Annotated[tuple[float, ...] | None, quantity_list("dimensionless", ge=0, le=1)] = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.times)
        for s in ("aileron", "elevator", "rudder", "throttle"):
            v = getattr(self, s)
            if v is not None and len(v) != n:
                raise ValueError(f"open_loop.{s}: one value per time is required ({n}), got {len(v)}")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("open_loop.times: must be strictly increasing")
        return self

    def table(self):
        n = len(self.times)
        cols = [getattr(self, s) or (0.0,) * n for s in ("aileron", "elevator", "rudder")]
        return jnp.asarray(self.times), jnp.asarray(list(zip(*cols, strict=True)), dtype=float)

    def throttle_table(self):
        """The throttle at each time (0 where the section gives none)."""
        return jnp.asarray(self.throttle or (0.0,) * len(self.times), dtype=float)


def _aero_factors_section():
    """``[plant.aero_factors]``: one optional factor per aerodynamic derivative of the vehicle."""
    from pydantic import create_model

    from rlvsim.vehicle.model import AERO_COEFFICIENTS

    fields: dict[str, Any] = {name: (Q("dimensionless", ge=-10, le=10), None) for name in AERO_COEFFICIENTS}
    return create_model("AeroFactorsSection", __base__=Strict, **fields)


if TYPE_CHECKING:  # made at import from AERO_COEFFICIENTS; what type checkers see of it

    class AeroFactorsSection(Strict):
        def __getattr__(self, name: str) -> float | None: ...

else:
    AeroFactorsSection = _aero_factors_section()


class PlantActuatorsSection(Strict):
    """Actuators of the plant that differ from the vehicle file's (the controllers model
    none): per surface (aileron, elevator, rudder)."""

    time_constant: Annotated[tuple[float, ...] | None, quantity_vec("time", 3, ge=0, le=10)] = None
    rate_limit: Annotated[tuple[float, ...] | None, quantity_vec("angular_rate", 3, gt=0)] = None
    position_limit: Annotated[tuple[float, ...] | None, quantity_vec("angle", 3, gt=0, le=math.pi / 2)] = None


class PlantSection(Strict):
    """How the flown plant differs from the vehicle file, which stays the controllers'
    nominal model: ``aero_factors`` multiply the plant's derivatives (``Cm_alpha = 1.5``
    flies 1.5 Cm_alpha); ``actuators`` replace the plant's actuator lag and limits."""

    aero_factors: AeroFactorsSection | None = None
    actuators: PlantActuatorsSection | None = None


def _realism_section():
    """``[realism]``: the seed of the non-ideal components' random numbers, and one
    optional section per component of ``rlvsim.realism`` (its ``Section``)."""
    from pydantic import create_model

    from rlvsim.realism import components

    fields: dict[str, Any] = {
        "seed": (int | None, Field(default=None, ge=0, le=2**63 - 1)),
        # components given here that are switched off (built, not acting: rlvsim.realism.build_chain)
        "off": (list[str], Field(default_factory=list)),
    }
    for key, cls in components().items():
        fields[key] = (cls.Section | None, None)

    def _off_given(model):
        keys = list(components())
        for name in model.off:
            if name not in keys:
                raise ValueError(f"off: unknown component {name!r}; allowed: {', '.join(keys)}")
            section = getattr(model, name)
            if section is None or (isinstance(section, list) and not section):
                raise ValueError(f"off: {name!r} is switched off but its section [realism.{name}] is not given")
        if len(set(model.off)) != len(model.off):
            raise ValueError("off: a component is named twice")
        return model

    # a decorated validator, as pydantic's create_model takes it (its annotation says a plain callable)
    validators: dict[str, Any] = {"_off_given": model_validator(mode="after")(_off_given)}
    return create_model("RealismSection", __base__=Strict, __validators__=validators, **fields)


if TYPE_CHECKING:  # made at import, one field per component of rlvsim.realism; what type checkers see of it

    class RealismSection(Strict):
        seed: int | None
        off: list[str]

        def __getattr__(self, name: str) -> Any: ...

else:
    RealismSection = _realism_section()


def timing_problems(
    sim: SimulationSection,
    dt_sample: float,
    what: str = "controller.sample_rate",
    measurement: MeasurementSection | None = None,
) -> list[tuple[str, str]]:
    """The one check of a closed loop's timing: the controller's sample period ``dt_sample``
    (s, set by ``what``) is a whole multiple of the step, the output interval a whole
    multiple of the sample period, a measurement delay a whole number of samples.
    ``(field, text)`` per problem; none when the timing fits."""
    problems = []
    sizes = f"(sample period {dt_sample:g} s, step {sim.step:g} s, output interval {sim.output_interval:g} s)"
    if not whole_multiple(dt_sample / sim.step):
        problems.append((what, f"the sample period must be a whole multiple of simulation.step {sizes}"))
    if not whole_multiple(sim.output_interval / dt_sample):
        problems.append(
            ("simulation.output_interval", f"must be a whole multiple of the controller's sample period {sizes}")
        )
    if measurement is not None and measurement.delay > 0 and not whole_multiple(measurement.delay / dt_sample):
        problems.append(
            (
                "measurement.delay",
                f"{measurement.delay:g} s; allowed: a whole number of controller samples ({dt_sample:g} s)",
            )
        )
    return problems


#: the arithmetic a run can be flown in (``rlvsim.sim.precision``)
PRECISIONS = ("float64", "float32")


def float32_refusal(earth_model: str) -> str | None:
    """Why ``simulation.precision = "float32"`` is refused with ``earth_model``, or None.

    A round Earth's inertial position is about 6.4e6 m from its centre, where a 32-bit
    number resolves 0.5 m: a step's displacement below that is lost, and one of a few
    metres is rounded by a tenth. Flown in float32, NESC check cases 1-16 (WGS-84) end
    up to 2,900 ft off in altitude after 30 s (docs/precision.md). On the flat Earth the
    position is measured from the scenario's origin, a few kilometres at most."""
    if earth_model == "flat":
        return None
    return (
        f'simulation.precision: "float32" is refused with earth.model = "{earth_model}": the inertial '
        "position (6.4e6 m from the Earth's centre) has a 32-bit resolution of 0.5 m, below a step's "
        "displacement (NESC cases in float32: hundreds of feet of altitude off in 30 s; docs/precision.md); "
        'allowed: precision = "float64", or earth.model = "flat"'
    )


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
    plant: PlantSection | None = None
    #: the non-ideal components (``rlvsim.realism``; docs/realism.md), all off when absent
    realism: RealismSection | None = None
    #: the attitude reference handed to every controller (control/reference.py); absent:
    #: the sines of ``[command.*]``
    reference: ReferenceSection | None = None
    #: ``[controllers.<name>]``: each controller's own parameters (validated by that controller)
    controllers: dict[str, dict] | None = None

    @model_validator(mode="after")
    def _float32_on_a_flat_earth(self):
        if self.simulation.precision == "float32":
            problem = float32_refusal(self.earth.model)
            if problem:
                raise ValueError(problem)
        return self

    @model_validator(mode="after")
    def _one_reference(self):
        if self.reference is not None and "command" in self.model_fields_set:
            raise ValueError("reference: give the attitude reference either as [reference] or as [command.*], not both")
        return self

    @model_validator(mode="after")
    def _closed_loop_timing(self):
        """With a controller's section, the ``[controller]`` sample period fits the step and
        the output interval (``timing_problems``; a controller with its own rate is checked
        when it is prepared)."""
        if not self.controllers:
            return self
        problems = timing_problems(self.simulation, 1.0 / self.controller.sample_rate, measurement=self.measurement)
        if problems:
            raise ValueError("; ".join(f"{f}: {t}" for f, t in problems[:1]))
        return self

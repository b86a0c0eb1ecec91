"""Closed-loop scenario sections: commands, perturbation, measurement.

Turns the validated ``[controller]``, ``[command.*]``, ``[perturbation]``,
``[disturbance]`` and ``[measurement]`` sections of a scenario file into the engine's
PyTrees. A controller's own parameters live with the controller
(``CafhcSection`` in ``control/cafhc.py``).
"""

from __future__ import annotations

import math
from typing import Literal

import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from rlvsim.config import InputError, Q, QVec, Strict
from rlvsim.control.cafhc import CafhcSection, fuzzy_centre_of, fuzzy_sets_of, gains_of  # noqa: F401 (re-exported)
from rlvsim.control.tracking import SineCommand
from rlvsim.dynamics.rigid_body import AttitudeChannelPerturbation
from rlvsim.sim.sensors import Sensor, SensorParams

class ControllerSection(Strict):
    sample_rate: Q("frequency", gt=0, le=1e6) = 1000.0


class ChannelCommand(Strict):
    offset: Q("angle") = 0.0
    amplitude: Q("angle", ge=0) = 0.0
    frequency: Q("angular_rate", ge=0) = 0.0
    phase: Q("angle") = 0.0


class CommandSection(Strict):
    roll: ChannelCommand = ChannelCommand()
    pitch: ChannelCommand = ChannelCommand()
    yaw: ChannelCommand = ChannelCommand()

    def params(self) -> SineCommand:
        chans = (self.roll, self.pitch, self.yaw)
        return SineCommand(*(jnp.array([getattr(c, k) for c in chans]) for k in ("offset", "amplitude", "frequency", "phase")))


class PerturbationSection(Strict):
    """Delta f = f_scale f, Delta g = g_scale g (NOTES.md item 8; docs/paper-notes.md)."""

    mode: Literal["attitude_channel", "aero_scale", "none"] = "attitude_channel"
    f_scale: QVec("dimensionless", 3, ge=-0.9, le=10) = (0.2, 0.2, 0.2)
    g_scale: QVec("dimensionless", 3, ge=-0.9, le=10) = (0.2, 0.2, 0.2)


class DisturbanceSection(Strict):
    """d_i(t) = bias_i + amplitude_i sin(frequency_i t), added to the Euler-angle accelerations."""

    enabled: bool = True
    bias: QVec("angular_acceleration", 3) = (0.0, 0.0, 0.0)
    amplitude: QVec("angular_acceleration", 3) = (0.0, 0.0, 0.0)
    frequency: QVec("angular_rate", 3, ge=0) = (0.0, 0.0, 0.0)


class MeasurementSection(Strict):
    attitude_noise_std: QVec("angle", 3, ge=0) = (0.0, 0.0, 0.0)
    rate_noise_std: QVec("angular_rate", 3, ge=0) = (0.0, 0.0, 0.0)
    delay: Q("time", ge=0, le=1.0) = 0.0
    seed: int = 0


def perturbation_of(pert: PerturbationSection | None, dist: DisturbanceSection | None):
    """The plant's attitude-channel perturbation, or None when there is none."""
    use_scale = pert is not None and pert.mode == "attitude_channel"
    use_d = dist is not None and dist.enabled
    if not (use_scale or use_d):
        return None
    z = jnp.zeros(3)
    return AttitudeChannelPerturbation(
        f_scale=jnp.asarray(pert.f_scale) if use_scale else z, g_scale=jnp.asarray(pert.g_scale) if use_scale else z,
        d_bias=jnp.asarray(dist.bias) if use_d else z, d_amplitude=jnp.asarray(dist.amplitude) if use_d else z,
        d_frequency=jnp.asarray(dist.frequency) if use_d else z)


def sensor_of(m: MeasurementSection | None, dt_sample: float):
    if m is None or (not any(m.attitude_noise_std) and not any(m.rate_noise_std) and m.delay == 0):
        return None, None
    k = m.delay / dt_sample
    if abs(k - round(k)) > 1e-6:
        raise InputError(f"measurement.delay: must be a whole number of controller samples ({dt_sample:g} s)")
    return Sensor(delay_samples=int(round(k))), SensorParams(
        attitude_noise_std=jnp.asarray(m.attitude_noise_std), rate_noise_std=jnp.asarray(m.rate_noise_std),
        seed=jnp.asarray(m.seed))

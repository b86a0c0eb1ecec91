"""Closed-loop scenario sections: commands, perturbation, measurement, controller gains.

Turns the validated ``[controller]``, ``[command.*]``, ``[perturbation]``,
``[disturbance]``, ``[measurement]`` and ``[cafhc]`` sections of a scenario file into
the engine's PyTrees. Riccati/Lyapunov solutions (eq. 26) are set-up work, done here
with SciPy.
"""

from __future__ import annotations

import math
from typing import Literal

import jax.numpy as jnp
import numpy as np
from pydantic import Field, model_validator

from rlvsim.config import InputError, Q, QVec, Strict
from rlvsim.control.cafhc import AdaptiveGains
from rlvsim.control.fuzzy import FuzzySets, uniform_sets
from rlvsim.control.riccati import error_dynamics, solve_tracking_riccati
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
    seed: int = Field(default=0, ge=0, le=2**63 - 1)  # a JAX PRNG key of a 64-bit seed


def _vec3_or_scalar(dim, **kw):
    return QVec(dim, 3, **kw)


#: ranges of the Riccati set-up's inputs in which eq. (26) is well-posed in float64
RICCATI_RANGE = {"k": (1e-3, 1e4), "rho": (1e-3, 1e3), "r": (1e-6, 1e6), "Q": (1e-6, 1e6)}


class CafhcSection(Strict):
    k1: QVec("per_second", 3, le=RICCATI_RANGE["k"][1]) = (5.0, 5.0, 5.0)
    k2: QVec("per_second2", 3, le=RICCATI_RANGE["k"][1]) = (40.0, 25.0, 30.0)
    rho: QVec("dimensionless", 3, ge=RICCATI_RANGE["rho"][0], le=RICCATI_RANGE["rho"][1]) = (0.2, 0.2, 0.2)
    r: QVec("dimensionless", 3, ge=RICCATI_RANGE["r"][0], le=RICCATI_RANGE["r"][1]) = None
    Q_diagonal: QVec("dimensionless", 2, ge=RICCATI_RANGE["Q"][0], le=RICCATI_RANGE["Q"][1]) = (1.0, 1.0)
    beta: QVec("dimensionless", 3, ge=0) = (1.0, 1.0, 1.0)
    alpha_F: QVec("per_second", 3, gt=0) = (12.0, 10.0, 12.0)
    gamma_f: QVec("dimensionless", 3, ge=0) = (100.0, 100.0, 90.0)
    gamma_g: Q("dimensionless", ge=0) = 95.0
    gamma_eps: QVec("dimensionless", 3, ge=0) = (0.12, 0.12, 0.12)
    eta_f: QVec("dimensionless", 3, ge=0) = (90.0, 85.0, 90.0)
    eta_g: Q("dimensionless", ge=0) = 90.0
    eps_f: QVec("dimensionless", 3, gt=0) = (0.12, 0.12, 0.12)
    eps_g: Q("dimensionless", gt=0) = 0.1
    Rx: Q("angle", gt=0)
    R0: Q("angle", ge=0)
    region_variable: Literal["error", "attitude"] = "error"
    boundary_layer: Q("dimensionless", ge=0) = 0.0
    regularisation: Q("dimensionless", gt=0, lt=1) = 1e-6
    fuzzy_sets: int = 5
    fuzzy_centre: QVec("angle", 3) = (0.0, 0.0, 0.0)
    fuzzy_half_range: QVec("angle", 3, gt=0) = None
    fuzzy_width_factor: Q("dimensionless", gt=0) = 1.0

    @model_validator(mode="after")
    def _checks(self):
        lo = RICCATI_RANGE["k"][0]
        for i, (k1, k2) in enumerate(zip(self.k1, self.k2)):
            if not (k1 > 0 and k2 > 0):
                raise ValueError(f"cafhc.k1, cafhc.k2: p(s) = s^2 + k1 s + k2 must be Hurwitz; channel {i}: "
                                 f"k1 = {k1:g}, k2 = {k2:g}; allowed: k1 > 0 and k2 > 0")
            if not (k1 >= lo and k2 >= lo):
                raise ValueError(f"cafhc.k1, cafhc.k2: channel {i}: k1 = {k1:g}, k2 = {k2:g}; allowed: "
                                 f"{lo:g}..{RICCATI_RANGE['k'][1]:g} (a well-posed Riccati set-up)")
        if not self.Rx > self.R0:
            raise ValueError(f"cafhc.R0: must be smaller than cafhc.Rx (got R0 = {math.degrees(self.R0):g} deg, "
                             f"Rx = {math.degrees(self.Rx):g} deg); allowed: 0 <= R0 < Rx")
        if not 1 <= self.fuzzy_sets <= 15:
            raise ValueError(f"cafhc.fuzzy_sets: {self.fuzzy_sets} is out of range; allowed: 1..15 per input")
        r = self.r if self.r is not None else tuple(2 * rho**2 for rho in self.rho)
        for i in range(3):  # the set-up's solve (eq. 26), before anything is computed
            A, B = error_dynamics(self.k1[i], self.k2[i])
            try:
                solve_tracking_riccati(A, B, np.diag(self.Q_diagonal), self.rho[i], r[i])
            except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
                text = str(exc).removeprefix("solve_tracking_riccati: ")
                raise ValueError(f"cafhc.rho, cafhc.r: channel {i}: {text}; allowed: rho, r, Q_diagonal for which "
                                 "eq. (26) has a symmetric positive definite solution") from None
        return self


def fuzzy_sets_of(c: CafhcSection) -> FuzzySets:
    half = c.fuzzy_half_range if c.fuzzy_half_range is not None else (c.Rx,) * 3
    base = uniform_sets(c.fuzzy_sets, half, c.fuzzy_width_factor)
    return FuzzySets(centres=base.centres + jnp.asarray(c.fuzzy_centre)[:, None], widths=base.widths)


def gains_of(c: CafhcSection) -> AdaptiveGains:
    r = c.r if c.r is not None else tuple(2 * rho**2 for rho in c.rho)
    PB = []
    for i in range(3):
        A, B = error_dynamics(c.k1[i], c.k2[i])
        try:
            sol = solve_tracking_riccati(A, B, np.diag(c.Q_diagonal), c.rho[i], r[i])
        except ValueError as exc:  # the schema solved it already; kept for sections built in code
            raise InputError(f"cafhc.rho, cafhc.r: channel {i}: {exc}") from None
        PB.append((sol.P @ B)[:, 0])
    v = lambda t: jnp.asarray(t, dtype=float)  # noqa: E731
    return AdaptiveGains(k1=v(c.k1), k2=v(c.k2), PB=jnp.asarray(np.array(PB)), r=v(r), beta=v(c.beta),
                         alpha_F=v(c.alpha_F), gamma_f=v(c.gamma_f), gamma_g=jnp.full((3, 3), c.gamma_g),
                         gamma_eps=v(c.gamma_eps), eta_f=v(c.eta_f), eta_g=jnp.full((3, 3), c.eta_g),
                         eps_f=v(c.eps_f), eps_g=jnp.full((3, 3), c.eps_g))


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

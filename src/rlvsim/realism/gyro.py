"""A rate-gyro triad: what the controller reads of the body rates ``omega_BI_B``.

Per gyro sample ``j`` (body axes, rad/s)::

    w_m = q * round(((I + S + M) w + b_0 + b_j + n_j) / q)        (q = 0: no rounding)
    S = diag(s),  s_i ~ N(0, sigma_s^2)                  drawn once per run
    M_ik ~ N(0, sigma_m^2) for i != k, M_ii = 0          drawn once per run (small angles, rad)
    b_0,i ~ N(0, sigma_0^2)                              drawn once per run (turn-on bias)
    b_j = exp(-dT/tau) b_{j-1} + sigma_b sqrt(1 - exp(-2 dT/tau)) u_j,   b_-1 ~ N(0, sigma_b^2)
    n_j = N / sqrt(T_g) v_j                               (u_j, v_j ~ N(0, I), white)

``w`` is the true ``omega_BI_B`` at the sample, ``T_g`` the gyro's sample period and
``dT`` the time between the gyro samples the controller reads (``T_g`` for a gyro slower
than the controller, the controller's period ``T_c`` for a faster one: the controller
reads the latest sample only, so the Gauss-Markov bias is stepped exactly over ``T_c``).
The Euler-angle rates follow through ``L(roll, pitch)`` of eq. (14), as
``rlvsim.dynamics.sensors`` does: ``euler_rates_m = euler_rates + L (w_m - w)``.

Sample rate: the gyro's period is a whole multiple ``m`` of the controller's (the gyro
samples at every ``m``-th controller sample, the first at the first, and its output is
held in between) or the controller's period a whole multiple of the gyro's (the
controller reads the latest sample, whose white noise is that of the gyro's period);
other ratios are refused.

Parameters (``[realism.gyro]``; each 0 = off, each the same on the three axes):

=========================  ===================  =====================================
``angle_random_walk``      N, rad/s^0.5         white rate noise (deg/h^0.5 in files)
``turn_on_bias``           sigma_0, rad/s       1-sigma of the bias drawn per run
``bias_instability``       sigma_b, rad/s       1-sigma of the Gauss-Markov bias
``bias_correlation_time``  tau, s               its correlation time (> 0 with sigma_b)
``scale_factor``           sigma_s, 1           1-sigma of each axis's scale error
``misalignment``           sigma_m, rad         1-sigma of each off-diagonal term of M
``quantization``           q, rad/s             output step
``sample_rate``            1/T_g, Hz            default: the controller's
=========================  ===================  =====================================

The scale factors, the misalignment and the turn-on bias are 1-sigma figures drawn once
per run (a flight unit's are unknown constants, a Monte Carlo samples them), from this
component's random stream: ``Gyro.draws(params, key)`` gives them again from the key
``Chain.init`` hands the gyro (``fold_in(PRNGKey(seed), Gyro.stream())``), and the
state holds them (``GyroState``). ``gyro_bias`` (``b_0 + b_j``) is recorded.

Typical values (1 sigma), from the sources named:

* tactical grade, Honeywell HG1700 (brochure N61-1619-000-001, as quoted by the
  NavToolkit ``hg1700_model`` documentation): bias 1 deg/h, ARW 0.125 deg/h^0.5 (max);
  the lower HG1700 grades are quoted up to about 0.3 deg/h^0.5 and 10 deg/h, scale
  factor about 150-300 ppm (commonly quoted figures, not confirmed in a retrieved
  source);
* fibre-optic, KVH gyros of the NovAtel SPAN-CPT (SPAN-CPT User Manual OM-20000122,
  Table 9): turn-on to turn-on bias repeatability 3 deg/h, in-run bias variation
  1 deg/h, scale factor error 1500 ppm, ARW 0.0667 deg/h^0.5;
* navigation grade, Honeywell HG9900 (brochure N61-1638-000-000, as quoted by NavToolkit
  ``hg9900_model``): bias 0.0035 deg/h, ARW 0.002 deg/h^0.5, scale factor 5 ppm;
* MEMS, Xsens MTi-1 (its datasheet table in Transactions on Aerospace Research,
  tar-2023-0022): in-run bias instability 10 deg/h, noise density 0.007 deg/s/Hz^0.5
  (0.42 deg/h^0.5);
* misalignment of a calibrated triad 0.1-1 mrad, a correlation time of 100-1000 s and a
  16-bit output over +-2000 deg/s (q = 0.061 deg/s): our choices, not from a source.

A datasheet's "bias instability" B is the flicker floor of the Allan deviation (0.664 B);
a first-order Gauss-Markov bias has its Allan-deviation maximum 0.618 sigma_b at an
averaging time 1.89 tau (computed from the Gauss-Markov Allan variance), so sigma_b of
about B with tau near the floor's averaging time / 1.89 reproduces the floor.

Not modelled: rate random walk and flicker noise beyond the one Gauss-Markov term,
g-sensitivity, temperature, scale-factor non-linearity and asymmetry, range saturation,
the gyro's bandwidth and anti-alias filtering (a faster gyro's samples are not averaged:
the controller reads the latest), the gyro's own latency, and the gyro's effect on the
attitude (the attitude the controller reads is the plant's, or ``[realism.navigation]``'s).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from rlvsim import linalg3 as la
from rlvsim._pytree import pytree_dataclass, replace
from rlvsim.config import InputError, Strict, quantity, whole_multiple
from rlvsim.dynamics.rotations import euler_kinematics_matrix
from rlvsim.realism.base import Component, RealismContext

_OFF_DIAGONAL = 1.0 - np.eye(3)


class GyroSection(Strict):
    """``[realism.gyro]``: a rate-gyro triad (1 sigma per axis; 0 = off)::

        w_m = q round(((I + S + M) w + b_0 + b_GM + n) / q)
        S = diag(s), s_i ~ N(0, scale_factor^2);  M_ik ~ N(0, misalignment^2), i != k
        b_0 ~ N(0, turn_on_bias^2);  n ~ N(0, angle_random_walk^2 / T_gyro)
        b_GM: first-order Gauss-Markov, std bias_instability, time bias_correlation_time

    ``sample_rate``: the gyro's (default: the controller's); its period a whole multiple
    of the controller's or the controller's a whole multiple of its."""

    angle_random_walk: Annotated[float, quantity("angle_random_walk", ge=0, le=math.radians(1.0))] = 0.0
    turn_on_bias: Annotated[float, quantity("angular_rate", ge=0, le=math.radians(30.0))] = 0.0
    bias_instability: Annotated[float, quantity("angular_rate", ge=0, le=math.radians(30.0))] = 0.0
    bias_correlation_time: Annotated[float, quantity("time", ge=0, le=1e6)] = 0.0
    scale_factor: Annotated[float, quantity("dimensionless", ge=0, le=0.1)] = 0.0
    misalignment: Annotated[float, quantity("angle", ge=0, le=0.05)] = 0.0
    quantization: Annotated[float, quantity("angular_rate", ge=0, le=math.radians(10.0))] = 0.0
    sample_rate: Annotated[float | None, quantity("frequency", gt=0, le=1e6)] = None

    @model_validator(mode="after")
    def _correlation_time(self):
        if self.bias_instability > 0 and self.bias_correlation_time <= 0:
            raise ValueError(
                "bias_correlation_time: must be > 0 s when bias_instability is given "
                f"({self.bias_instability:g} rad/s); allowed: > 0 s"
            )
        return self


@pytree_dataclass
class GyroParams:
    """The gyro's numbers (SI), per body axis: 1-sigma figures of ``GyroSection``."""

    angle_random_walk: jnp.ndarray  # (3,) rad/s^0.5
    turn_on_bias: jnp.ndarray  # (3,) rad/s
    bias_instability: jnp.ndarray  # (3,) rad/s
    bias_correlation_time: jnp.ndarray  # (3,) s
    scale_factor: jnp.ndarray  # (3,) 1
    misalignment: jnp.ndarray  # (3, 3) rad, zero diagonal
    quantization: jnp.ndarray  # () rad/s, 0: off


@pytree_dataclass
class GyroState:
    """The gyro between samples: its random key, the per-run draws, the Gauss-Markov bias
    of its latest sample, its latest output (held between samples of a slower gyro) and
    the number of controller samples seen."""

    key: jnp.ndarray
    turn_on_bias: jnp.ndarray  # (3,) rad/s, b_0
    scale_factor: jnp.ndarray  # (3,) 1, s
    misalignment: jnp.ndarray  # (3, 3) rad, M
    bias: jnp.ndarray  # (3,) rad/s, b_GM of the latest gyro sample
    output: jnp.ndarray  # (3,) rad/s, w_m of the latest gyro sample
    count: jnp.ndarray  # controller samples seen


def gauss_markov_factors(sigma, tau, dt):
    """``(phi, drive)`` of the exact discretisation of a first-order Gauss-Markov process
    of stationary std ``sigma`` and correlation time ``tau`` over ``dt``:
    ``x_{k+1} = phi x_k + drive u_k``, ``phi = exp(-dt/tau)``, ``drive = sigma sqrt(1 -
    phi^2)`` (``tau = 0``: the white limit, ``phi = 0``)."""
    on = tau > 0
    safe = jnp.where(on, tau, 1.0)
    phi = jnp.where(on, jnp.exp(-dt / safe), 0.0)
    drive = sigma * jnp.where(on, jnp.sqrt(-jnp.expm1(-2.0 * dt / safe)), 1.0)
    return phi, drive


def quantise(x, q):
    """``x`` rounded to whole multiples of ``q`` (``q = 0``: unchanged)."""
    on = q > 0
    safe = jnp.where(on, q, 1.0)
    return jnp.where(on, safe * jnp.round(x / safe), x)


@dataclasses.dataclass(frozen=True)
class Gyro(Component):
    """The gyro triad (static: ``hold`` controller samples per gyro sample, the gyro's
    sample period ``period`` (s) and the Gauss-Markov step ``bias_step`` (s))."""

    key: ClassVar[str] = "gyro"
    stage: ClassVar[str] = "measurement"
    order: ClassVar[int] = 20
    Section: ClassVar[type] = GyroSection
    RECORDS: ClassVar[dict] = {
        "gyro_bias": (("body_axis",), "rad/s", "gyro bias, turn-on plus Gauss-Markov (p, q, r)"),
    }

    hold: int = 1
    period: float = 1e-3
    bias_step: float = 1e-3

    @classmethod
    def build(cls, section: GyroSection, ctx: RealismContext):
        dt = float(ctx.dt_sample)
        hold, period = 1, dt
        if section.sample_rate is not None:
            t_gyro = 1.0 / section.sample_rate
            if whole_multiple(t_gyro / dt):
                hold = int(round(t_gyro / dt))
                period = hold * dt
            elif whole_multiple(dt / t_gyro):
                period = dt / round(dt / t_gyro)
            else:
                rate = 1.0 / dt
                raise InputError.at(
                    ctx.source,
                    "realism.gyro.sample_rate",
                    f"{section.sample_rate:g} Hz against the controller's {rate:g} Hz; allowed: a rate whose "
                    f"period is a whole multiple of the controller's sample period ({rate:g} Hz / m: {rate:g}, "
                    f"{rate / 2:g}, {rate / 3:g}, ... Hz) or a whole multiple of the controller's rate "
                    f"(m x {rate:g} Hz: {2 * rate:g}, {3 * rate:g}, ... Hz)",
                )
        s = section
        v = lambda x: jnp.full(3, float(x), dtype=jnp.float64)  # noqa: E731
        params = GyroParams(
            angle_random_walk=v(s.angle_random_walk),
            turn_on_bias=v(s.turn_on_bias),
            bias_instability=v(s.bias_instability),
            bias_correlation_time=v(s.bias_correlation_time),
            scale_factor=v(s.scale_factor),
            misalignment=jnp.asarray(float(s.misalignment) * _OFF_DIAGONAL),
            quantization=jnp.asarray(float(s.quantization), dtype=jnp.float64),
        )
        return cls(hold=hold, period=period, bias_step=hold * dt), params

    def draws(self, params: GyroParams, key) -> dict:
        """The per-run draws from the key ``init`` gets: ``turn_on_bias`` (3,) rad/s,
        ``scale_factor`` (3,), ``misalignment`` (3, 3) rad and the Gauss-Markov bias
        before the first sample ``bias`` (3,) rad/s."""
        _, k = jax.random.split(key)
        k0, ks, km, kb = jax.random.split(k, 4)
        return {
            "turn_on_bias": params.turn_on_bias * jax.random.normal(k0, (3,)),
            "scale_factor": params.scale_factor * jax.random.normal(ks, (3,)),
            "misalignment": params.misalignment * jax.random.normal(km, (3, 3)),
            "bias": params.bias_instability * jax.random.normal(kb, (3,)),
        }

    def init(self, params: GyroParams, key, meas0) -> GyroState:
        run, _ = jax.random.split(key)
        d = self.draws(params, key)
        return GyroState(
            key=run,
            turn_on_bias=d["turn_on_bias"],
            scale_factor=d["scale_factor"],
            misalignment=d["misalignment"],
            bias=d["bias"],
            output=jnp.asarray(meas0.omega_BI_B),
            count=jnp.asarray(0),
        )

    def measure(self, params: GyroParams, state: GyroState, t, meas):
        key, k_bias, k_noise = jax.random.split(state.key, 3)
        w = meas.omega_BI_B
        phi, drive = gauss_markov_factors(params.bias_instability, params.bias_correlation_time, self.bias_step)
        bias = phi * state.bias + drive * jax.random.normal(k_bias, (3,))
        gain = jnp.eye(3) + jnp.diag(state.scale_factor) + state.misalignment
        noise = params.angle_random_walk / math.sqrt(self.period) * jax.random.normal(k_noise, (3,))
        output = quantise(la.mv(gain, w) + state.turn_on_bias + bias + noise, params.quantization)
        if self.hold > 1:  # a slower gyro: a new sample every hold-th controller sample
            fire = state.count % self.hold == 0
            bias = jnp.where(fire, bias, state.bias)
            output = jnp.where(fire, output, state.output)
        seen = replace(
            meas,
            omega_BI_B=output,
            euler_rates=meas.euler_rates + la.mv(euler_kinematics_matrix(meas.roll, meas.pitch), output - w),
        )
        state = replace(state, key=key, bias=bias, output=output, count=state.count + 1)
        return state, seen, {"gyro_bias": state.turn_on_bias + bias}


COMPONENT = Gyro

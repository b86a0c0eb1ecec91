"""Linearisation about a trim point, and the modes of motion.

``linearize(scenario, at=trim_point)`` differentiates the plant's equations
(``rigid_body.evaluate``) with ``jax.jacfwd`` in the named flight state of
``rlvsim.sim.flight``::

    states   V, alpha, beta, p, q, r, phi, theta, psi, h     (SI, radians)
    inputs   aileron, elevator, rudder                      (surface positions, rad)
             and throttle (0..1) where the vehicle has propulsion
    outputs  the states and n_z (normal load factor, -F_z/(m g0), 1 in level flight)

``d(ds)/dt = A ds + B du``, ``dy = C ds + D du`` about the trim point. The actuators are
bypassed: the inputs are the surfaces' positions (the paper's RLV has ideal actuators;
for lagged ones, append ``1/(tau s + 1)`` per surface). ``drift`` is ``ds/dt`` at the
point itself: zero in the trimmed components, and for a trim that leaves some free (the
along-track deceleration of a glider, the force equations of a moments trim) it is what
the linear model omits.

Modes: the eigenvalues of A, a complex pair counted once. Each is assigned to the
longitudinal or the lateral-directional motion by its participation factors
``|w_ik v_ik|`` (left and right eigenvectors, normalised per mode to sum 1; they do not
depend on the units of the states), then named (docs/trim.md):

* longitudinal: ``short period`` where alpha and q participate at least as much as V,
  theta and h (the short period of a statically unstable airframe splits into two real
  roots, both named so); else, oscillatory: ``phugoid``; real: ``height`` where h has
  half the participation or more, ``speed`` where V has, else ``phugoid``;
* lateral, oscillatory: the fastest pair is the Dutch roll, a slower one ``roll-spiral``;
* lateral, real: ``heading`` where psi dominates, else the fastest remaining is ``roll``,
  the slowest ``spiral`` (the others ``lateral``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from rlvsim.sim.flight import FLIGHT_STATE, FLIGHT_UNITS, LONGITUDINAL, control_names, flight_rates

if TYPE_CHECKING:
    from rlvsim.sim.trim import TrimPoint

OUTPUTS = FLIGHT_STATE + ("n_z",)
OUTPUT_UNITS = {**FLIGHT_UNITS, "n_z": "1"}


@dataclass(frozen=True)
class Mode:
    """One mode of motion (SI). ``eigenvalue``: the root (of a pair, the one with positive
    imaginary part), 1/s. ``natural_frequency`` ``|lambda|`` (rad/s), ``damping_ratio``
    ``-Re/|lambda|``, ``time_constant`` ``1/|Re|`` (s; inf for a zero root), ``time_to_double``
    ``ln 2 / Re`` for an unstable mode (None when stable), ``time_to_half`` ``ln 2 / -Re`` for a
    stable one (None when unstable), ``period`` ``2 pi / Im`` of an oscillatory one.
    ``participation``: the participation factors by state (sum 1)."""

    name: str
    eigenvalue: complex
    oscillatory: bool
    stable: bool
    natural_frequency: float
    damping_ratio: float
    time_constant: float
    time_to_double: float | None
    time_to_half: float | None
    period: float | None
    longitudinal_fraction: float
    participation: dict[str, float]


def _mode_of(name, lam: complex, part: dict[str, float], lon_frac: float) -> Mode:
    re, im = float(lam.real), float(abs(lam.imag))
    wn = float(abs(lam))
    osc = im > 0.0
    return Mode(
        name=name,
        eigenvalue=complex(re, im),
        oscillatory=osc,
        stable=re < 0.0,
        natural_frequency=wn,
        damping_ratio=(-re / wn) if wn > 0 else float("nan"),
        time_constant=(1.0 / abs(re)) if re != 0.0 else math.inf,
        time_to_double=(math.log(2.0) / re) if re > 0.0 else None,
        time_to_half=(math.log(2.0) / -re) if re < 0.0 else None,
        period=(2.0 * math.pi / im) if osc else None,
        longitudinal_fraction=lon_frac,
        participation=part,
    )


def identify_modes(A, states=FLIGHT_STATE, *, imag_tol: float = 1e-9, zero_tol: float = 1e-12) -> tuple[Mode, ...]:
    """The modes of ``A`` (states named ``states``, from ``LONGITUDINAL`` and ``LATERAL``),
    named by the rule of the module's docstring; sorted longitudinal first, fastest first
    within a name. A real part below ``zero_tol * max(1, max |lambda|)`` is round-off of a
    zero root and is set to 0 (a neutral mode: not stable, time constant inf)."""
    import scipy.linalg

    A = np.asarray(A, dtype=float)
    lam, W, V = scipy.linalg.eig(A, left=True, right=True)
    P = np.abs(np.conj(W) * V)  # participation of state k in mode i: |w_ki^* v_ki|
    P = P / np.where(P.sum(axis=0) > 0, P.sum(axis=0), 1.0)
    idx = {n: k for k, n in enumerate(states)}
    lon_k = [idx[n] for n in LONGITUDINAL if n in idx]
    scale = max(1.0, float(np.max(np.abs(lam))))
    seen = []
    for i, ev in enumerate(lam):
        if ev.imag < -imag_tol * scale:
            continue  # the conjugate of a pair is listed once
        is_osc = abs(ev.imag) > imag_tol * scale
        re = ev.real if abs(ev.real) > zero_tol * scale else 0.0  # round-off of a zero root
        lam_i = complex(re, abs(ev.imag)) if is_osc else complex(re, 0.0)
        part = {n: float(P[k, i]) for n, k in idx.items()}
        seen.append((lam_i, part, float(P[lon_k, i].sum())))

    def share(part, names):
        return sum(part.get(n, 0.0) for n in names)

    lon = [m for m in seen if m[2] >= 0.5]
    lat = [m for m in seen if m[2] < 0.5]
    named = []
    for m in lon:
        part = m[1]
        if share(part, ("alpha", "q")) >= share(part, ("V", "theta", "h")):
            name = "short period"
        elif m[0].imag > 0:
            name = "phugoid"
        elif part.get("h", 0.0) >= 0.5:
            name = "height"
        elif part.get("V", 0.0) >= 0.5:
            name = "speed"
        else:
            name = "phugoid"
        named.append((name, m))
    lat_osc = sorted((m for m in lat if m[0].imag > 0), key=lambda m: -abs(m[0]))
    for j, m in enumerate(lat_osc):
        named.append(("Dutch roll" if j == 0 else "roll-spiral", m))
    lat_real = [m for m in lat if m[0].imag == 0]
    heading = [m for m in lat_real if m[1].get("psi", 0.0) >= 0.5]
    rest = sorted((m for m in lat_real if m[1].get("psi", 0.0) < 0.5), key=lambda m: -abs(m[0]))
    for j, m in enumerate(rest):
        name = "roll" if j == 0 else ("spiral" if j == len(rest) - 1 else "lateral")
        named.append((name, m))
    for m in heading:
        named.append(("heading", m))
    order = {
        "short period": 0,
        "phugoid": 1,
        "speed": 2,
        "height": 3,
        "Dutch roll": 4,
        "roll": 5,
        "roll-spiral": 6,
        "lateral": 7,
        "spiral": 8,
        "heading": 9,
    }
    named.sort(key=lambda nm: (order[nm[0]], -abs(nm[1][0])))
    return tuple(_mode_of(name, lam_i, part, frac) for name, (lam_i, part, frac) in named)


@dataclass(frozen=True)
class LinearModel:
    """A linear model about a trim point: ``sys`` (``control.StateSpace`` with named states,
    inputs and outputs), its ``modes``, the ``trim`` point and the ``drift`` (ds/dt at the
    point, by state name, SI)."""

    sys: Any  # a control.StateSpace (python-control has no type information)
    modes: tuple[Mode, ...]
    trim: TrimPoint
    drift: dict[str, float]

    @property
    def A(self) -> np.ndarray:
        return np.asarray(self.sys.A)

    @property
    def B(self) -> np.ndarray:
        return np.asarray(self.sys.B)

    @property
    def C(self) -> np.ndarray:
        return np.asarray(self.sys.C)

    @property
    def D(self) -> np.ndarray:
        return np.asarray(self.sys.D)

    def modes_table(self):
        """One row per mode: eigenvalue, frequency (rad/s), damping, time constant (s),
        time to double or half (s), period (s), and the two states that participate most."""
        import pandas as pd

        rows = []
        for m in self.modes:
            top = sorted(m.participation.items(), key=lambda kv: -kv[1])[:2]
            rows.append(
                {
                    "mode": m.name,
                    "real_1_s": m.eigenvalue.real,
                    "imag_rad_s": m.eigenvalue.imag,
                    "natural_frequency_rad_s": m.natural_frequency,
                    "damping_ratio": m.damping_ratio,
                    "time_constant_s": m.time_constant,
                    "time_to_double_s": m.time_to_double,
                    "time_to_half_s": m.time_to_half,
                    "period_s": m.period,
                    "stable": m.stable,
                    "dominant_states": ", ".join(f"{n} {v:.2f}" for n, v in top),
                }
            )
        return pd.DataFrame(rows)


@jax.jit
def _matrices(s, u, latitude, longitude, p):
    """A, B, C, D and ds/dt at (s, u): one forward-mode Jacobian of [ds/dt, n_z]. ``u``:
    the three surfaces, and a fourth element, the throttle, where the vehicle has one."""

    def h(ss, uu):
        sdot, n_z, _ = flight_rates(ss, uu[:3], p, latitude, longitude, throttle=uu[3] if uu.shape[0] > 3 else 0.0)
        return jnp.concatenate([sdot, jnp.atleast_1d(n_z)])

    Js, Ju = jax.jacfwd(h, argnums=(0, 1))(s, u)
    n = s.shape[0]
    C = jnp.concatenate([jnp.eye(n), Js[n:]])
    D = jnp.concatenate([jnp.zeros((n, u.shape[0])), Ju[n:]])
    return Js[:n], Ju[:n], C, D, h(s, u)[:n]


@jax.jit
def flight_rates_at(s, u, latitude, longitude, p):
    """``ds/dt`` of the flight state (compiled; for finite differences and checks); ``u`` as
    in ``_matrices``."""
    return flight_rates(s, u[:3], p, latitude, longitude, throttle=u[3] if u.shape[0] > 3 else 0.0)[0]


def linearize(scenario, at=None, **trim_options) -> LinearModel:
    """The linear model of ``scenario`` (a ``Scenario``, shipped name or TOML path) about
    the trim point ``at`` (a ``TrimPoint``; default ``trim(scenario, **trim_options)``),
    on the same plant (nominal, or perturbed when the trim was)."""
    import control

    from rlvsim.scenario import Scenario, load_scenario
    from rlvsim.sim.trim import trim

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if at is None:
        at = trim(scenario, **trim_options)
    elif trim_options:
        raise TypeError("linearize: give a trim point (at=) or trim options, not both")
    p = scenario.plant_params(perturbed=at.perturbed)
    fs = at.flight_state
    s0 = jnp.asarray([fs[n] for n in FLIGHT_STATE])
    inputs = control_names(p.vehicle)
    u0 = jnp.asarray([at.controls[n] for n in inputs])
    A, B, C, D, sdot = (np.asarray(a) for a in _matrices(s0, u0, at.latitude, at.longitude, p))
    sys = control.ss(
        A,
        B,
        C,
        D,
        states=list(FLIGHT_STATE),
        inputs=list(inputs),
        outputs=list(OUTPUTS),
        name=f"{scenario.name}_linear",
    )
    return LinearModel(
        sys=sys, modes=identify_modes(A), trim=at, drift={n: float(sdot[k]) for k, n in enumerate(FLIGHT_STATE)}
    )

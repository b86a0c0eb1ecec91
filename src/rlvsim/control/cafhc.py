"""Compound adaptive fuzzy H-infinity attitude controller (CAFHC), eq. (24)-(62).

The tracking controller (24)-(25) with fuzzy estimates of the uncertainties
(21)-(23), the identification model with its low-pass filter (34)-(35) and the
adaptive laws (37); the stabilisation controller (49) with the boundary-adaptive
estimates (54); and their blend (61) with the continuous weight of NOTES.md item 13.
Adaptive parameters, the identification model's rate estimate and the boundary
estimates are the controller's state, integrated by explicit Euler at the sample
period. Interpretations (docs/paper-notes.md):

* ``region_variable = "error"`` (default): the fuzzy region ``Omega`` (and the blend
  of eq. 62) is measured on the tracking-error vector (rad); ``"attitude"``: on the
  attitude angles, the literal reading of NOTES.md item 14;
* ``fuzzy_input = "attitude"`` (default): the fuzzy basis (23) is fed the attitude
  angles ``x_i``, as the paper writes (the membership functions are "for flight
  attitude x_i"), with sets centred on a stated attitude; ``"error"``: fed the
  tracking error. The fuzzy input is kept separate from the region variable;
* outside ``Omega`` the fuzzy basis is zero (the paper, Section 3.2.2);
* the indices of (37), (49), (54) run over the column j of g (NOTES.md item 15);
* every ``sgn`` has an optional boundary layer (NOTES.md item 16; 0 = the paper);
* ``g + dg`` is inverted with a regularised inverse when ill conditioned, and the
  number of such samples is counted in the state (``n_regularised``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, ClassVar, Literal

import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from rlvsim import linalg3 as la
from rlvsim._pytree import is_traced, pytree_dataclass
from rlvsim.config import InputError, Strict, quantity, quantity_vec
from rlvsim.control.fuzzy import FuzzySets, basis, n_rules, uniform_sets
from rlvsim.control.riccati import error_dynamics, lyapunov_PB, solve_tracking_riccati
from rlvsim.control.tracking import (
    AdaptiveParameters,
    adaptive_advance,
    adaptive_zeros,
    blend_weight,
    fuzzy_estimate,
    regularised_solve,
    sgn,
)
from rlvsim.control.tunable import Tunable
from rlvsim.dynamics.attitude_model import attitude_model
from rlvsim.dynamics.rigid_body import plant_input
from rlvsim.vehicle.model import Vehicle


@pytree_dataclass
class AdaptiveGains:
    """Table 2 (SI, rad). Per channel (3,) unless noted; ``PB`` (3, 2) is ``P_i B_i``."""

    k1: jnp.ndarray
    k2: jnp.ndarray
    PB: jnp.ndarray
    r: jnp.ndarray
    beta: jnp.ndarray
    alpha_F: jnp.ndarray
    gamma_f: jnp.ndarray
    gamma_g: jnp.ndarray  # (3, 3)
    gamma_eps: jnp.ndarray
    eta_f: jnp.ndarray
    eta_g: jnp.ndarray  # (3, 3)
    eps_f: jnp.ndarray
    eps_g: jnp.ndarray  # (3, 3)


@pytree_dataclass
class CafhcParams:
    nominal: Vehicle
    gains: AdaptiveGains
    sets: FuzzySets
    Rx: float
    R0: float
    boundary_layer: float
    regularisation: float
    dt: float


@pytree_dataclass
class CafhcState:
    theta_f: AdaptiveParameters  # (3, W): .value
    theta_g: AdaptiveParameters  # (3, 3, W): .value
    xhat_dot: jnp.ndarray  # (3,) identification model's Euler-rate estimate (rad/s)
    m_f: jnp.ndarray  # (3,)
    m_g: jnp.ndarray  # (3, 3)
    n_regularised: jnp.ndarray


def tracking_signals(p: CafhcParams, t, meas, ref, region_variable: str, fuzzy_input: str = "attitude"):
    """Errors, model, fuzzy basis and the tracking-controller ingredients at one sample.

    ``region_variable`` (``"error"`` or ``"attitude"``) is the vector whose norm decides
    ``Omega`` and the blend; ``fuzzy_input`` (the same choices) is what the basis is fed."""
    x = jnp.stack([meas.roll, meas.pitch, meas.yaw])
    xdot = meas.euler_rates
    yd, yd_dot, yd_ddot = ref.y, ref.y_dot, ref.y_ddot
    e, edot = yd - x, yd_dot - xdot
    g_ = p.gains
    KE = g_.k2 * e + g_.k1 * edot
    s = g_.PB[:, 0] * e + g_.PB[:, 1] * edot
    f, gm = attitude_model(p.nominal, meas)
    z = e if region_variable == "error" else x
    norm_z = la.norm(z)
    inside = norm_z <= p.Rx
    xi = basis(p.sets, e if fuzzy_input == "error" else x) * inside
    return dict(x=x, xdot=xdot, yd=yd, yd_ddot=yd_ddot, e=e, s=s, KE=KE, f=f, g=gm, xi=xi, norm_z=norm_z)


def tracking_control(p: CafhcParams, sig, theta_f, theta_g):
    """Eq. (24)-(25): ``u_T = (g + dg^)^-1 (-f - df^ + yd'' + KE + u_h)``."""
    df_hat = fuzzy_estimate(theta_f, sig["xi"])
    dg_hat = fuzzy_estimate(theta_g, sig["xi"])
    u_h = sig["s"] / p.gains.r
    rhs = -sig["f"] - df_hat + sig["yd_ddot"] + sig["KE"] + u_h
    u_T, ill = regularised_solve(sig["g"] + dg_hat, rhs, p.regularisation)
    return u_T, df_hat, dg_hat, ill


@dataclasses.dataclass(frozen=True)
class CAFHC:
    """The paper's compound controller behind the ``Controller`` interface."""

    region_variable: str = "error"
    fuzzy_input: str = "attitude"
    name: ClassVar[str] = "cafhc"
    Parameters: ClassVar[type[CafhcSection] | None] = None  # CafhcSection, set below
    DIAGNOSTICS: ClassVar[dict | None] = None  # set below

    @classmethod
    def build(cls, c: CafhcSection, ctx) -> tuple[CAFHC, CafhcParams]:
        """The controller and its parameters from its section and the ``DesignContext``
        (nominal vehicle, initial attitude, sample period)."""
        return cls(region_variable=c.region_variable, fuzzy_input=c.fuzzy_input), cafhc_params(c, ctx)

    def init(self, p: CafhcParams, meas) -> CafhcState:
        W = n_rules(p.sets)
        return CafhcState(
            theta_f=adaptive_zeros((3,), W),
            theta_g=adaptive_zeros((3, 3), W),
            xhat_dot=meas.euler_rates,
            m_f=jnp.zeros(3),
            m_g=jnp.zeros((3, 3)),
            n_regularised=jnp.asarray(0),
        )

    def step(self, p: CafhcParams, st: CafhcState, t, meas, ref):
        g_ = p.gains
        sig = tracking_signals(p, t, meas, ref, self.region_variable, self.fuzzy_input)
        s, xi, f, gm = sig["s"], sig["xi"], sig["f"], sig["g"]
        theta_f, theta_g = st.theta_f.value, st.theta_g.value
        u_T, df_hat, dg_hat, ill_T = tracking_control(p, sig, theta_f, theta_g)
        # stabilisation controller, eq. (49)
        v_f = -sgn(s, p.boundary_layer) * st.m_f
        u_a = -f - v_f + sig["yd_ddot"] + sig["KE"]
        v_g = -sgn(s[:, None] * u_a[None, :], p.boundary_layer) * st.m_g
        u_H, ill_H = regularised_solve(gm + v_g, u_a, p.regularisation)
        tau = blend_weight(sig["norm_z"], p.R0, p.Rx)
        u = tau * u_H + (1.0 - tau) * u_T  # eq. (61)
        # identification model (34)-(35) and adaptive laws (37)
        eps_F = st.xhat_dot - sig["xdot"]
        v = -g_.beta * sgn(eps_F, p.boundary_layer)
        xhat_ddot = -g_.alpha_F * eps_F + f + df_hat + la.mv(gm + dg_hat, u_T) + v
        drive = s + g_.gamma_eps * eps_F
        # boundary estimates (54)
        m_f_dot = g_.eta_f * (jnp.abs(s) - g_.eps_f * st.m_f)
        m_g_dot = g_.eta_g * (jnp.abs(s[:, None] * u_H[None, :]) - g_.eps_g * st.m_g)
        dt = p.dt
        new = CafhcState(
            theta_f=adaptive_advance(theta_f, -(g_.gamma_f * drive), xi, dt),
            theta_g=adaptive_advance(theta_g, -(g_.gamma_g * drive[:, None] * u_T[None, :]), xi, dt),
            xhat_dot=st.xhat_dot + dt * xhat_ddot,
            m_f=st.m_f + dt * m_f_dot,
            m_g=st.m_g + dt * m_g_dot,
            n_regularised=st.n_regularised + (ill_T | ill_H).astype(st.n_regularised.dtype),
        )
        info = dict(
            tau=tau,
            u_T=u_T,
            u_H=u_H,
            eps_F_norm=la.norm(eps_F),
            theta_f_norm=la.norm(theta_f, axis=None),
            theta_g_norm=la.norm(theta_g, axis=None),
            m_f_norm=la.norm(st.m_f, axis=None),
            m_g_norm=la.norm(st.m_g, axis=None),
            xi_max=jnp.max(xi),
        )
        return new, plant_input(deflection_command=u), info


#: ranges of the Riccati set-up's inputs in which eq. (26) is well-posed in float64
RICCATI_RANGE = {"k": (1e-3, 1e4), "rho": (1e-3, 1e3), "r": (1e-6, 1e6), "Q": (1e-6, 1e6)}


class CafhcSection(Strict):
    k1: Annotated[tuple[float, ...], quantity_vec("per_second", 3, le=RICCATI_RANGE["k"][1]), Tunable(0.5, 50.0)] = (
        5.0,
        5.0,
        5.0,
    )
    k2: Annotated[tuple[float, ...], quantity_vec("per_second2", 3, le=RICCATI_RANGE["k"][1]), Tunable(1.0, 1000.0)] = (
        40.0,
        25.0,
        30.0,
    )
    rho: Annotated[
        tuple[float, ...],
        quantity_vec("dimensionless", 3, ge=RICCATI_RANGE["rho"][0], le=RICCATI_RANGE["rho"][1]),
        Tunable(0.01, 10.0),
    ] = (0.2, 0.2, 0.2)
    r: Annotated[
        tuple[float, ...] | None, quantity_vec("dimensionless", 3, ge=RICCATI_RANGE["r"][0], le=RICCATI_RANGE["r"][1])
    ] = None
    Q_diagonal: Annotated[
        tuple[float, ...], quantity_vec("dimensionless", 2, ge=RICCATI_RANGE["Q"][0], le=RICCATI_RANGE["Q"][1])
    ] = (1.0, 1.0)
    beta: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=0), Tunable(0.01, 100.0)] = (
        1.0,
        1.0,
        1.0,
    )
    alpha_F: Annotated[tuple[float, ...], quantity_vec("per_second", 3, gt=0), Tunable(0.5, 500.0)] = (
        12.0,
        10.0,
        12.0,
    )
    gamma_f: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=0), Tunable(1.0, 1e4)] = (
        100.0,
        100.0,
        90.0,
    )
    gamma_g: Annotated[float, quantity("dimensionless", ge=0), Tunable(1.0, 1e4)] = 95.0
    gamma_eps: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=0), Tunable(1e-3, 10.0)] = (
        0.12,
        0.12,
        0.12,
    )
    eta_f: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, ge=0), Tunable(1.0, 1e4)] = (
        90.0,
        85.0,
        90.0,
    )
    eta_g: Annotated[float, quantity("dimensionless", ge=0), Tunable(1.0, 1e4)] = 90.0
    eps_f: Annotated[tuple[float, ...], quantity_vec("dimensionless", 3, gt=0), Tunable(1e-3, 10.0)] = (
        0.12,
        0.12,
        0.12,
    )
    eps_g: Annotated[float, quantity("dimensionless", gt=0), Tunable(1e-3, 10.0)] = 0.1
    Rx: Annotated[float, quantity("angle", gt=0)]
    R0: Annotated[float, quantity("angle", ge=0)]
    region_variable: Literal["error", "attitude"] = "error"
    #: what the fuzzy basis (23) is fed: the attitude angles (the paper) or the tracking error
    fuzzy_input: Literal["attitude", "error"] = "attitude"
    boundary_layer: Annotated[float, quantity("dimensionless", ge=0)] = 0.0
    regularisation: Annotated[float, quantity("dimensionless", gt=0, lt=1)] = 1e-6
    fuzzy_sets: int = 5
    #: centre of the sets per input; absent: the initial attitude (fuzzy_input "attitude") or 0 ("error")
    fuzzy_centre: Annotated[tuple[float, ...] | None, quantity_vec("angle", 3)] = None
    fuzzy_half_range: Annotated[tuple[float, ...] | None, quantity_vec("angle", 3, gt=0)] = None
    fuzzy_width_factor: Annotated[float, quantity("dimensionless", gt=0)] = 1.0

    @model_validator(mode="after")
    def _checks(self):
        lo = RICCATI_RANGE["k"][0]
        for i, (k1, k2) in enumerate(zip(self.k1, self.k2, strict=True)):
            if not (k1 > 0 and k2 > 0):
                raise ValueError(
                    f"cafhc.k1, cafhc.k2: p(s) = s^2 + k1 s + k2 must be Hurwitz; channel {i}: "
                    f"k1 = {k1:g}, k2 = {k2:g}; allowed: k1 > 0 and k2 > 0"
                )
            if not (k1 >= lo and k2 >= lo):
                raise ValueError(
                    f"cafhc.k1, cafhc.k2: channel {i}: k1 = {k1:g}, k2 = {k2:g}; allowed: "
                    f"{lo:g}..{RICCATI_RANGE['k'][1]:g} (a well-posed Riccati set-up)"
                )
        if not self.Rx > self.R0:
            raise ValueError(
                f"cafhc.R0: must be smaller than cafhc.Rx (got R0 = {math.degrees(self.R0):g} deg, "
                f"Rx = {math.degrees(self.Rx):g} deg); allowed: 0 <= R0 < Rx"
            )
        if not 1 <= self.fuzzy_sets <= 15:
            raise ValueError(f"cafhc.fuzzy_sets: {self.fuzzy_sets} is out of range; allowed: 1..15 per input")
        r = self.r if self.r is not None else tuple(2 * rho**2 for rho in self.rho)
        for i in range(3):  # the set-up's solve (eq. 26), before anything is computed
            A, B = error_dynamics(self.k1[i], self.k2[i])
            try:
                solve_tracking_riccati(A, B, np.diag(self.Q_diagonal), self.rho[i], r[i])
            except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
                text = str(exc).removeprefix("solve_tracking_riccati: ")
                raise ValueError(
                    f"cafhc.rho, cafhc.r: channel {i}: {text}; allowed: rho, r, Q_diagonal for which "
                    "eq. (26) has a symmetric positive definite solution"
                ) from None
        return self


def fuzzy_centre_of(c: CafhcSection, initial_attitude=(0.0, 0.0, 0.0)) -> tuple[float, ...]:
    """The sets' centre per input (rad): ``fuzzy_centre`` when given, else the scenario's
    initial attitude for attitude inputs and zero for error inputs."""
    if c.fuzzy_centre is not None:
        return tuple(c.fuzzy_centre)
    return tuple(float(a) for a in initial_attitude) if c.fuzzy_input == "attitude" else (0.0, 0.0, 0.0)


def fuzzy_sets_of(c: CafhcSection, initial_attitude=(0.0, 0.0, 0.0)) -> FuzzySets:
    """Gaussian sets spread over ``fuzzy_half_range`` (default Rx) about ``fuzzy_centre_of``."""
    half = c.fuzzy_half_range if c.fuzzy_half_range is not None else (c.Rx,) * 3
    base = uniform_sets(c.fuzzy_sets, half, c.fuzzy_width_factor)
    centre = fuzzy_centre_of(c, initial_attitude)
    return FuzzySets(centres=base.centres + jnp.asarray(centre)[:, None], widths=base.widths)


def gains_of(c: CafhcSection) -> AdaptiveGains:
    """The adaptive laws' gains, and ``P B`` of eq. (26) per channel. Traced in a tuned
    ``k1``, ``k2``, ``rho`` or ``Q_diagonal`` (rlvsim.control.tunable), ``P B`` is the
    Lyapunov form's closed form (``lyapunov_PB``), which needs ``r = 2 rho^2`` (``r`` not
    given: the paper's choice); on the host it is SciPy's solution of each branch."""
    v = lambda t: jnp.asarray(t, dtype=float)  # noqa: E731
    if is_traced(c.k1, c.k2, c.rho, c.Q_diagonal, c.r):
        if c.r is not None:
            raise InputError(
                "cafhc.r: tuning k1, k2, rho or Q_diagonal needs r left out (r = 2 rho^2, the Lyapunov "
                "form of eq. 26); allowed: a section without r, or tune only the adaptive gains"
            )
        return _gains(c, lyapunov_PB(v(c.k1), v(c.k2), v(c.Q_diagonal)), 2.0 * v(c.rho) ** 2)
    r = c.r if c.r is not None else tuple(2 * rho**2 for rho in c.rho)
    PB = []
    for i in range(3):
        A, B = error_dynamics(c.k1[i], c.k2[i])
        try:
            sol = solve_tracking_riccati(A, B, np.diag(c.Q_diagonal), c.rho[i], r[i])
        except ValueError as exc:  # the schema solved it already; kept for sections built in code
            raise InputError(f"cafhc.rho, cafhc.r: channel {i}: {exc}") from None
        PB.append((sol.P @ B)[:, 0])
    return _gains(c, jnp.asarray(np.array(PB)), v(r))


def _gains(c: CafhcSection, PB, r) -> AdaptiveGains:
    v = lambda t: jnp.asarray(t, dtype=float)  # noqa: E731
    return AdaptiveGains(
        k1=v(c.k1),
        k2=v(c.k2),
        PB=PB,
        r=r,
        beta=v(c.beta),
        alpha_F=v(c.alpha_F),
        gamma_f=v(c.gamma_f),
        gamma_g=jnp.full((3, 3), c.gamma_g),
        gamma_eps=v(c.gamma_eps),
        eta_f=v(c.eta_f),
        eta_g=jnp.full((3, 3), c.eta_g),
        eps_f=v(c.eps_f),
        eps_g=jnp.full((3, 3), c.eps_g),
    )


def cafhc_params(c: CafhcSection, ctx) -> CafhcParams:
    """``CafhcParams`` of a section in a ``DesignContext``: the nominal vehicle as the
    model, fuzzy sets centred per ``fuzzy_centre_of`` on the initial attitude."""
    return CafhcParams(
        nominal=ctx.vehicle,
        gains=gains_of(c),
        sets=fuzzy_sets_of(c, ctx.initial_attitude),
        Rx=c.Rx,
        R0=c.R0,
        boundary_layer=c.boundary_layer,
        regularisation=c.regularisation,
        dt=ctx.sample_period,
    )


#: what ``step`` reports each sample: key -> (dims after time, SI unit, long name)
DIAGNOSTICS = {
    "tau": ((), "1", "blend weight tau, eq. (62)"),
    "u_T": (("surface",), "rad", "tracking controller's deflection u_T, eq. (25)"),
    "u_H": (("surface",), "rad", "stabilisation controller's deflection u_H, eq. (49)"),
    "eps_F_norm": ((), "rad/s", "norm of the identification error eps_F, eq. (34)"),
    "theta_f_norm": ((), "1", "norm of the fuzzy parameters theta_f"),
    "theta_g_norm": ((), "1", "norm of the fuzzy parameters theta_g"),
    "m_f_norm": ((), "1", "norm of the boundary estimates m_f"),
    "m_g_norm": ((), "1", "norm of the boundary estimates m_g"),
    "xi_max": ((), "1", "largest fuzzy basis function, eq. (23)"),
}
CAFHC.Parameters = CafhcSection
CAFHC.DIAGNOSTICS = DIAGNOSTICS
CONTROLLER = CAFHC

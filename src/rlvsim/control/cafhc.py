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

import jax.numpy as jnp

from rlvsim import linalg3 as la
from rlvsim._pytree import pytree_dataclass
from rlvsim.dynamics.attitude_model import attitude_model
from rlvsim.control.fuzzy import FuzzySets, basis, n_rules
from rlvsim.control.tracking import (AdaptiveParameters, SineCommand, adaptive_advance, adaptive_zeros, blend_weight,
                                     command, fuzzy_estimate, regularised_solve, sgn)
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
    command: SineCommand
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


def tracking_signals(p: CafhcParams, t, meas, region_variable: str, fuzzy_input: str = "attitude"):
    """Errors, model, fuzzy basis and the tracking-controller ingredients at one sample.

    ``region_variable`` (``"error"`` or ``"attitude"``) is the vector whose norm decides
    ``Omega`` and the blend; ``fuzzy_input`` (the same choices) is what the basis is fed."""
    x = jnp.stack([meas.roll, meas.pitch, meas.yaw])
    xdot = meas.euler_rates
    yd, yd_dot, yd_ddot = command(p.command, t)
    e, edot = yd - x, yd_dot - xdot
    g_ = p.gains
    KE = g_.k2 * e + g_.k1 * edot
    s = g_.PB[:, 0] * e + g_.PB[:, 1] * edot
    f, gm = attitude_model(p.nominal, meas)
    z = e if region_variable == "error" else x
    norm_z = jnp.sqrt(la.dot(z, z))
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
    name: str = "cafhc"

    def init(self, p: CafhcParams, meas) -> CafhcState:
        W = n_rules(p.sets)
        return CafhcState(theta_f=adaptive_zeros((3,), W), theta_g=adaptive_zeros((3, 3), W), xhat_dot=meas.euler_rates,
                          m_f=jnp.zeros(3), m_g=jnp.zeros((3, 3)), n_regularised=jnp.asarray(0))

    def step(self, p: CafhcParams, st: CafhcState, t, meas):
        g_ = p.gains
        sig = tracking_signals(p, t, meas, self.region_variable, self.fuzzy_input)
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
        new = CafhcState(theta_f=adaptive_advance(theta_f, -(g_.gamma_f * drive), xi, dt),
                         theta_g=adaptive_advance(theta_g, -(g_.gamma_g * drive[:, None] * u_T[None, :]), xi, dt),
                         xhat_dot=st.xhat_dot + dt * xhat_ddot, m_f=st.m_f + dt * m_f_dot,
                         m_g=st.m_g + dt * m_g_dot,
                         n_regularised=st.n_regularised + (ill_T | ill_H).astype(st.n_regularised.dtype))
        info = dict(command=sig["yd"], error=sig["e"], tau=tau, u_T=u_T, u_H=u_H, eps_F=eps_F,
                    theta_f_norm=jnp.sqrt(jnp.sum(theta_f**2)), theta_g_norm=jnp.sqrt(jnp.sum(theta_g**2)),
                    m_f_norm=jnp.sqrt(jnp.sum(st.m_f**2)), m_g_norm=jnp.sqrt(jnp.sum(st.m_g**2)),
                    xi_max=jnp.max(xi), n_regularised=st.n_regularised)
        return new, plant_input(deflection_command=u), info
CONTROLLER = CAFHC

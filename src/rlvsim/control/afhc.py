"""Adaptive fuzzy H-infinity control (AFHC), the paper's comparison (NOTES.md item 17).

The tracking controller of eq. (24)-(25) with the fuzzy estimates of eq. (21)-(22)
and the adaptive laws driven by the tracking error alone,
``theta_f' = -gamma_f s xi``, ``theta_g' = -gamma_g s xi u_Tj``: no identification
model and no stabilisation controller (tau = 0 always). It takes the same
parameters as CAFHC (``CafhcParams``) and ignores those it has no use for.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from rlvsim import linalg3 as la
from rlvsim._pytree import pytree_dataclass
from rlvsim.control.cafhc import (
    DIAGNOSTICS,
    CafhcParams,
    CafhcSection,
    cafhc_params,
    tracking_control,
    tracking_signals,
)
from rlvsim.control.fuzzy import n_rules
from rlvsim.control.tracking import AdaptiveParameters, adaptive_advance, adaptive_zeros
from rlvsim.dynamics.rigid_body import plant_input


@pytree_dataclass
class AfhcState:
    theta_f: AdaptiveParameters  # (3, W): .value
    theta_g: AdaptiveParameters  # (3, 3, W): .value
    n_regularised: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class AFHC:
    region_variable: str = "error"
    fuzzy_input: str = "attitude"
    name: ClassVar[str] = "afhc"
    #: the same gains as CAFHC: ``[controllers.afhc]``, else ``[controllers.cafhc]`` (or ``[cafhc]``)
    Parameters: ClassVar[type] = CafhcSection
    parameter_sections: ClassVar[tuple[str, ...]] = ("cafhc",)
    #: the section's tunable fields that AFHC's law uses (the others act in CAFHC's
    #: identification model and stabilisation controller only)
    tunable: ClassVar[tuple[str, ...]] = ("k1", "k2", "rho", "gamma_f", "gamma_g")
    DIAGNOSTICS: ClassVar[dict] = DIAGNOSTICS

    @classmethod
    def build(cls, c: CafhcSection, ctx) -> tuple[AFHC, CafhcParams]:
        return cls(region_variable=c.region_variable, fuzzy_input=c.fuzzy_input), cafhc_params(c, ctx)

    def init(self, p: CafhcParams, meas) -> AfhcState:
        W = n_rules(p.sets)
        return AfhcState(
            theta_f=adaptive_zeros((3,), W), theta_g=adaptive_zeros((3, 3), W), n_regularised=jnp.asarray(0)
        )

    def step(self, p: CafhcParams, st: AfhcState, t, meas, ref):
        g_ = p.gains
        sig = tracking_signals(p, t, meas, ref, self.region_variable, self.fuzzy_input)
        s, xi = sig["s"], sig["xi"]
        theta_f, theta_g = st.theta_f.value, st.theta_g.value
        u_T, _, _, ill = tracking_control(p, sig, theta_f, theta_g)
        new = AfhcState(
            theta_f=adaptive_advance(theta_f, -(g_.gamma_f * s), xi, p.dt),
            theta_g=adaptive_advance(theta_g, -(g_.gamma_g * s[:, None] * u_T[None, :]), xi, p.dt),
            n_regularised=st.n_regularised + ill.astype(st.n_regularised.dtype),
        )
        zero3 = jnp.zeros(3)
        info = dict(
            tau=jnp.zeros(()),
            u_T=u_T,
            u_H=zero3,
            eps_F_norm=jnp.zeros(()),
            theta_f_norm=la.norm(theta_f, axis=None),
            theta_g_norm=la.norm(theta_g, axis=None),
            m_f_norm=jnp.zeros(()),
            m_g_norm=jnp.zeros(()),
            xi_max=jnp.max(xi),
        )
        return new, plant_input(deflection_command=u_T), info


CONTROLLER = AFHC

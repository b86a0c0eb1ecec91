"""
Your own controller
===================

A controller is a small frozen dataclass with ``build``, ``init`` and ``step``, written
against rlvsim's public interface (docs/controllers.md builds one step by step). This one
is a PD law on the Euler angles with a feed-forward of the trim deflection that
``build`` computes from the ``DesignContext`` (the nominal vehicle at the start):

    u = u_trim + Kp e + Kd e'        e = y_d - [roll, pitch, yaw],  e' = y_d' - Euler rates

It is defined here, in the script, and flown on the first 3 s of the paper's case 2.
"""

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

import rlvsim
from rlvsim import pytree_dataclass
from rlvsim.config import QVec, Strict
from rlvsim.control.base import ControllerBase, attitude_of
from rlvsim.dynamics.rigid_body import plant_input
from rlvsim.scenario import load_scenario

# %%
# The parameters, with units
# --------------------------
# A ``Strict`` pydantic model: the scenario's ``[controllers.trim_pd]`` section (or the
# ``params=`` of ``simulate``) is validated against it, a unit on every number.


class TrimPDParameters(Strict):
    kp: QVec("dimensionless", 3) = (3.0, -5.0, 3.0)  # rad of deflection per rad of error
    kd: QVec("time", 3) = (0.5, -1.5, 1.0)  # rad of deflection per rad/s of error rate


# %%
# The numbers the loop carries
# ----------------------------
# A PyTree: traced by ``jit``, batched by a campaign's ``vmap``, differentiable.


@pytree_dataclass
class TrimPDParams:
    kp: jnp.ndarray  # (3,)
    kd: jnp.ndarray  # (3,) s
    u_trim: jnp.ndarray  # (3,) rad


# %%
# The controller
# --------------
# ``build`` runs once, on the host, against the ``DesignContext``; ``init`` and ``step``
# are pure JAX functions. ``DIAGNOSTICS`` declares what ``step`` records besides the
# command.


@dataclasses.dataclass(frozen=True)
class TrimPD(ControllerBase):
    name: ClassVar[str] = "trim_pd"
    Parameters: ClassVar[type] = TrimPDParameters
    DIAGNOSTICS: ClassVar[dict] = {"u_pd": (("surface",), "rad", "PD part of the command")}

    @classmethod
    def build(cls, parameters, ctx):
        u_trim = jnp.asarray(ctx.trim_deflection())  # -g^-1 f at the first measurement
        return cls(), TrimPDParams(kp=jnp.asarray(parameters.kp), kd=jnp.asarray(parameters.kd), u_trim=u_trim)

    def init(self, params, meas):
        return jnp.zeros(())  # no state

    def step(self, params, state, t, meas, ref):
        e = ref.y - attitude_of(meas)
        e_dot = ref.y_dot - meas.euler_rates
        u_pd = params.kp * e + params.kd * e_dot
        return state, plant_input(deflection_command=params.u_trim + u_pd), {"u_pd": u_pd}


# %%
# Fly it
# ------
# ``simulate`` takes a controller by its registered name, as ``path/to/file.py:Class``,
# or as the class itself, as here for one defined in a script or a notebook. A controller
# in a module of its own is named by that file's path (``examples/controllers/pd.py:PD``),
# or registered as an entry point of its package.
case2 = load_scenario("case2").with_duration(3.0)
result = rlvsim.simulate(case2, TrimPD, params={"kp": {"value": [3, -6, 3], "unit": "1"}})
print(result.status.name, "controller", result.controller)
result.metrics(t_start=1.0)[["channel", "max_abs_error", "rms_error", "iae", "effort"]]

# %%
# ``result.plot()`` draws the panels the run recorded (attitude and command, error,
# deflections):
fig = result.plot()

# %%
# The recorded diagnostic, in degrees at the edge, with its units:
ds = result.dataset
print(ds["u_pd"].attrs)
print(ds["u_pd"].sel(time=[0.0, 1.0, 2.0, 3.0], method="nearest").round(3).values)

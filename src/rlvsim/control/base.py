"""The controller interface: every controller, shipped or the user's own.

A controller is a small hashable object (its structure: static under ``jit``) whose
class declares its parameters and builds itself from a scenario:

``name: str``
    the name it is registered and selected by (``--controller NAME``);
``Parameters``
    a pydantic model (``rlvsim.config.Strict``, with ``Q``/``QVec`` quantities: a unit
    on every number) for its scenario section ``[controllers.<name>]``, or a separate
    TOML file holding the same keys (``--controller-params FILE``); ``None`` when it has
    no parameters;
``parameter_sections: tuple[str, ...]`` (optional)
    further section names it reads when ``[controllers.<name>]`` is absent (AFHC reads
    CAFHC's gains);
``build(parameters, scenario) -> (controller, params)`` (classmethod)
    set-up work (Riccati solutions, pole placement, LQR) in NumPy/SciPy; returns the
    object and the PyTree of numbers that the loop carries (batched under ``vmap``,
    differentiable).

Optional, for a controller that is more than an attitude law (the DAVE-ML autopilot of
``rlvsim.control.daveml_controller``):

``sample_rate: float``
    its own sample rate (Hz) instead of the scenario's ``[controller] sample_rate``;
``initial_state(params, scenario) -> PlantState``
    the state the run starts from instead of the scenario's ``[initial]`` (a trim);
``tracks_reference: bool``
    False for a controller that ignores ``ref``: the run records no attitude command
    and tracking error.

and two pure functions over PyTrees:

``init(params, meas) -> state``
    the controller's own state (adaptive parameters, integrators) at the first sample;
``step(params, state, t, meas, ref) -> (state, PlantInput, info)``
    one sample: the new state, the command held until the next sample, and a dict of
    diagnostics (arrays, fixed shapes) that the simulation records.

``meas`` is what the controller measures (``FlightOutputs``, through the sensor model);
``ref`` is the reference at ``t`` (``ReferenceSample``: ``y``, ``y_dot``, ``y_ddot`` per
channel roll, pitch, yaw; rad, rad/s, rad/s^2), evaluated by the simulation from the
scenario's ``[reference]``. A controller owns no command. The simulation records the
reference and the tracking error itself.

Controllers are found by name through the entry-point group ``rlvsim.controllers``
(``rlvsim.control.registry``), so another package can add one; a file works too:
``--controller path/to/file.py:ClassName``. docs/controllers.md builds one step by step.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from rlvsim.control.reference import ReferenceSample
from rlvsim.dynamics.rigid_body import FlightOutputs, PlantInput

__all__ = ["Controller", "ReferenceSample", "attitude_of"]


class Controller(Protocol):
    name: str
    Parameters: ClassVar[Any]

    @classmethod
    def build(cls, parameters: Any, scenario: Any) -> tuple["Controller", Any]: ...

    def init(self, params: Any, meas: FlightOutputs) -> Any: ...

    def step(self, params: Any, state: Any, t, meas: FlightOutputs,
             ref: ReferenceSample) -> tuple[Any, PlantInput, dict]: ...


def attitude_of(meas: FlightOutputs):
    """The measured attitude ``[roll, pitch, yaw]`` (rad), the order of the reference's channels."""
    import jax.numpy as jnp

    return jnp.stack([meas.roll, meas.pitch, meas.yaw])

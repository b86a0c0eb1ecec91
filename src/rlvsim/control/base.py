"""The controller interface: every controller, shipped or the user's own.

A controller is a small hashable object (its structure: static under ``jit``) whose
class declares its parameters and builds itself against a ``DesignContext``:

``name: str``
    the name it is registered and selected by (``--controller NAME``);
``Parameters``
    a pydantic model (``rlvsim.config.Strict``, with ``Q``/``QVec`` quantities: a unit
    on every number) for its scenario section ``[controllers.<name>]``, or a separate
    TOML file holding the same keys (``--controller-params FILE``); ``None`` when it has
    no parameters;
``build(parameters, ctx) -> (controller, params)`` (classmethod)
    set-up work (Riccati solutions, pole placement, LQR) in NumPy/SciPy against ``ctx``,
    the ``DesignContext`` the simulation builds (the nominal vehicle and plant, the first
    measurement, the sample period, the attitude model, trim and linearisation); returns
    the object and the PyTree of numbers that the loop carries (batched under ``vmap``,
    differentiable);

and two pure functions over PyTrees:

``init(params, meas) -> state``
    the controller's own state (adaptive parameters, integrators) at the first sample;
``step(params, state, t, meas, ref) -> (state, PlantInput, info)``
    one sample: the new state, the command held until the next sample, and a dict of
    diagnostics (arrays, fixed shapes) that the simulation records. The sample period is
    ``ctx.sample_period`` in ``build``: keep it in ``params`` where ``step`` needs it.

``ControllerBase`` gives the optional members their defaults:

``parameter_sections: tuple[str, ...]``
    further section names it reads when ``[controllers.<name>]`` is absent (AFHC reads
    CAFHC's gains);
``DIAGNOSTICS: dict``
    ``info`` key -> ``(dims after time, SI unit, long name)``, for the recorded dataset;
``sample_rate: float | None``
    its own sample rate (Hz) instead of the scenario's ``[controller] sample_rate``;
``tracks_reference: bool``
    False for a controller that ignores ``ref``: the run records no attitude command
    and tracking error;
``trim_request(params) -> TrimRequest | None``
    ask the simulation to trim the start with the controller in the loop
    (``rlvsim.sim.trim.trim_in_loop``): the DAVE-ML autopilot's trim inputs.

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

import dataclasses
import functools
from collections.abc import Callable
from typing import Any, ClassVar, Protocol, TypeVar

import jax
import numpy as np
from jax.typing import ArrayLike

from rlvsim.control.reference import ReferenceSample
from rlvsim.dynamics.initial import InitialConditions
from rlvsim.dynamics.rigid_body import FlightOutputs, PlantInput, PlantParams, PlantState
from rlvsim.vehicle.model import Vehicle

_T = TypeVar("_T")

__all__ = ["Controller", "ControllerBase", "DesignContext", "ReferenceSample", "TrimRequest", "attitude_of"]


class Controller(Protocol):
    name: str
    Parameters: ClassVar[Any]

    @classmethod
    def build(cls, parameters: Any, ctx: DesignContext) -> tuple[Controller, Any]: ...

    def init(self, params: Any, meas: FlightOutputs) -> Any: ...

    def step(
        self, params: Any, state: Any, t: ArrayLike, meas: FlightOutputs, ref: ReferenceSample
    ) -> tuple[Any, PlantInput, dict[str, Any]]: ...


@dataclasses.dataclass(frozen=True)
class TrimRequest:
    """What a controller asks the simulation to trim before the run.

    The unknowns are the initial pitch and the controller parameters named in ``free``
    (scalars of its params PyTree, e.g. a trim throttle and stick); the residual is the
    longitudinal part of the Earth-relative acceleration in local NED (along the velocity
    and down) and the pitch acceleration at the start, with the controller's command at the
    first sample applied (level, unaccelerated flight with the controller in the loop; the
    lateral components are reported, not solved: ``rlvsim.sim.trim.trim_in_loop``).
    ``stages``: the parameter sets solved in turn, each from the previous solution (e.g.
    first with the feedback off, robust from any guess, then in the case's mode)."""

    free: tuple[str, ...]
    stages: tuple[Any, ...]
    iterations: int = 40
    tol: float = 1e-12


class ControllerBase:
    """Defaults of the interface's optional members; subclass it (a frozen dataclass
    subclass is fine) and define ``name``, ``Parameters``, ``build``, ``init``, ``step``."""

    name: ClassVar[str] = ""
    Parameters: ClassVar[Any] = None
    parameter_sections: ClassVar[tuple[str, ...]] = ()
    DIAGNOSTICS: ClassVar[dict[str, tuple[tuple[str, ...], str, str]]] = {}
    sample_rate: float | None = None  # an attribute: a built controller may carry its own
    tracks_reference: ClassVar[bool] = True

    def trim_request(self, params: Any) -> TrimRequest | None:
        return None


@jax.jit
def _attitude_model_compiled(vehicle: Vehicle, meas: FlightOutputs) -> tuple[jax.Array, jax.Array]:
    """``rlvsim.dynamics.attitude_model.attitude_model``, compiled as one program: a table
    vehicle's model evaluated op by op would compile each of its hundreds of operations on
    its own (about 20 s for the winged cone)."""
    from rlvsim.dynamics.attitude_model import attitude_model

    return attitude_model(vehicle, meas)


@dataclasses.dataclass(frozen=True, eq=False)
class DesignContext:
    """What a controller's ``build`` may design against, built by the simulation from the
    scenario (SI, rad). Everything here is *nominal*: the vehicle file as it is, without
    the scenario's ``[plant]`` mismatch, ``[perturbation]`` or ``[disturbance]`` (those are
    the truth the controller does not know).

    * ``vehicle``: the nominal vehicle (``Vehicle``: mass, aerodynamics, actuators);
    * ``plant``: the nominal plant (``PlantParams``: Earth, wind, vehicle);
    * ``initial_state``: the state at the start (``PlantState``);
    * ``initial``: the initial condition as the scenario states it (``InitialConditions``);
    * ``measurement``: the first measurement, at the start, on the nominal plant (``FlightOutputs``);
    * ``sample_period``: the controller's sample period (s);
    * ``reference``: the attitude reference the run flies (``ReferenceProfile``), or None;
    * ``source``: the scenario file, for messages.

    Methods (computed on first use and cached):

    * ``attitude_model(meas=None) -> (f, g)``: the paper's ``x'' = f + g u`` of the nominal
      vehicle at ``meas`` (default the first measurement): f (3,) rad/s^2, g (3, 3)
      rad/s^2 per rad; NumPy;
    * ``trim_deflection()``: ``-g^-1 f`` at the first measurement (rad);
    * ``attitude_linearization(u)``: ``(A21, A22)``, ``d(f + g u)/dx`` and ``d(f + g u)/dx'`` at
      the start (1/s^2, 1/s);
    * ``trim(**options)``: the 6-DoF trim at the initial condition (``rlvsim.sim.trim.trim``);
    * ``linearize(**options)``: the linear model there (``rlvsim.sim.linearize.linearize``).
    """

    vehicle: Vehicle
    plant: PlantParams
    initial_state: PlantState
    initial: InitialConditions
    #: the first measurement's evaluation, called on the first use of ``measurement``
    #: (a law that does not read it does not pay for tracing and compiling the plant)
    _measure: Callable[[], FlightOutputs]
    sample_period: float
    reference: Any = None
    source: str = "scenario"
    # (what they return, a TrimPoint and a LinearModel, lives in rlvsim.sim: a room above)
    _trim: Callable[..., Any] | None = None
    _linearize: Callable[..., Any] | None = None

    @functools.cached_property
    def measurement(self) -> FlightOutputs:
        """The first measurement, at the start, on the nominal plant."""
        return self._measure()

    @property
    def initial_attitude(self) -> tuple[float, float, float]:
        """The initial roll, pitch and yaw (rad) as the scenario states them."""
        i = self.initial
        return float(i.roll), float(i.pitch), float(i.yaw)

    @property
    def position_limit(self) -> np.ndarray:
        """The nominal actuators' position limits (rad): aileron, elevator, rudder."""
        return np.asarray(self.vehicle.actuators.position_limit, dtype=float)

    def attitude_model(self, meas: FlightOutputs | None = None) -> tuple[np.ndarray, np.ndarray]:
        if meas is None:
            return self._model0
        f, g = _attitude_model_compiled(self.vehicle, meas)
        return np.asarray(f, dtype=float), np.asarray(g, dtype=float)

    @functools.cached_property
    def _model0(self) -> tuple[np.ndarray, np.ndarray]:
        f, g = _attitude_model_compiled(self.vehicle, self.measurement)
        return np.asarray(f, dtype=float), np.asarray(g, dtype=float)

    def trim_deflection(self) -> np.ndarray:
        f0, g0 = self.attitude_model()
        return -np.linalg.solve(g0, f0)

    def attitude_linearization(self, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        from rlvsim.control._baseline import linearise

        A21, A22, _ = linearise(self, u)
        return A21, A22

    def trim(self, **options: Any) -> Any:
        if self._trim is None:
            raise ValueError("this design context has no trim (built without a scenario)")
        return self._cached("trim", self._trim, options)

    def linearize(self, **options: Any) -> Any:
        if self._linearize is None:
            raise ValueError("this design context has no linearisation (built without a scenario)")
        return self._cached("linearize", self._linearize, options)

    def _cached(self, what: str, fn: Callable[..., _T], options: dict[str, Any]) -> _T:
        cache = self.__dict__.setdefault("_cache", {})
        key = (what, tuple(sorted(options.items())))
        if key not in cache:
            cache[key] = fn(**options)
        value: _T = cache[key]
        return value


def attitude_of(meas: FlightOutputs) -> jax.Array:
    """The measured attitude ``[roll, pitch, yaw]`` (rad), the order of the reference's channels."""
    import jax.numpy as jnp

    return jnp.stack([meas.roll, meas.pitch, meas.yaw])

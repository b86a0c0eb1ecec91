"""Vehicle parts from DAVE-ML (AIAA S-119) files: table aerodynamics, propulsion, mass.

A vehicle file may take its aerodynamics, its propulsion and its mass properties from
DAVE-ML models (``[daveml]`` section, docs/scenarios.md). The models keep their own
units (the NASA F-16 files: ft, slug, deg, lbf); this module is the one place where
they are converted to rlvsim's SI and radians, at the model's boundary:

* aerodynamics (``TableAero``): inputs true airspeed (ft/s), alpha and beta (deg),
  body rates p, q, r (rad/s, relative to the air mass, as the linear model), surface
  deflections aileron, elevator, rudder (deg, in the model's own sign convention); outputs
  the body-axis coefficients CX, CY, CZ, Cl, Cm, Cn about the moment reference centre
  (MRC). Forces ``F = qbar S C``; moments ``L = qbar S b Cl``, ``M = qbar S c Cm``,
  ``N = qbar S b Cn`` about the MRC, then transferred to the centre of mass:
  ``M_cm = M_mrc - r x F`` with ``r`` = CM - MRC in body axes (from the mass model).
* propulsion (``TablePropulsion``): input throttle ``PlantInput.throttle`` in 0..1,
  given to the model as a percentage (the F-16's power-lever angle PLA = 100 throttle,
  0..100 %), altitude (ft) and Mach; outputs body force (lbf) and moment (ft lbf), the
  force acting at the centre of mass (the model states no point of application).
* mass properties: evaluated once, when the vehicle is loaded, at the file's constant
  inputs (F-16: ``vrsPositionOfCM`` = 25 % MAC): mass (slug), inertia (slug ft^2) and
  the CM position relative to the MRC (ft).

The models' variables are found by their standard (``isStdAIAA``) names, listed in
``AERO_NAMES``, ``PROP_NAMES`` and ``MASS_NAMES``; a file lacking one is refused with a
message naming the file and the variable.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from rlvsim._pytree import pytree_dataclass, static_field
from rlvsim.config import InputError
from rlvsim.units import DEG, FT, LBF, SLUG
from rlvsim.vehicle.tables import body_loads

#: rlvsim quantity -> DAVE-ML variable name (``name`` attribute) and the unit it must have.
AERO_NAMES = {
    "airspeed": ("trueAirspeed", "ft_s"),
    "alpha": ("angleOfAttack", "deg"),
    "beta": ("angleOfSideslip", "deg"),
    "p": ("bodyAngularRate_Roll", "rad_s"),
    "q": ("bodyAngularRate_Pitch", "rad_s"),
    "r": ("bodyAngularRate_Yaw", "rad_s"),
    "aileron": ("aileronDeflection", "deg"),
    "elevator": ("elevatorDeflection", "deg"),
    "rudder": ("rudderDeflection", "deg"),
    "chord": ("referenceWingChord", "ft"),
    "span": ("referenceWingSpan", "ft"),
    "area": ("referenceWingArea", "ft2"),
    "CX": ("aeroBodyForceCoefficient_X", "nd"),
    "CY": ("aeroBodyForceCoefficient_Y", "nd"),
    "CZ": ("aeroBodyForceCoefficient_Z", "nd"),
    "Cl": ("aeroBodyMomentCoefficient_Roll", "nd"),
    "Cm": ("aeroBodyMomentCoefficient_Pitch", "nd"),
    "Cn": ("aeroBodyMomentCoefficient_Yaw", "nd"),
}
PROP_NAMES = {
    "power": ("powerLeverAngle", "pct"),
    "altitude": ("altitudeMSL", "ft"),
    "mach": ("mach", "nd"),
    "FX": ("thrustBodyForce_X", "lbf"),
    "FY": ("thrustBodyForce_Y", "lbf"),
    "FZ": ("thrustBodyForce_Z", "lbf"),
    "L": ("thrustBodyMoment_Roll", "ftlbf"),
    "M": ("thrustBodyMoment_Pitch", "ftlbf"),
    "N": ("thrustBodyMoment_Yaw", "ftlbf"),
}
MASS_NAMES = {
    "mass": ("totalMass", "slug"),
    "Jxx": ("bodyMomentOfInertia_Roll", "slugft2"),
    "Jyy": ("bodyMomentOfInertia_Pitch", "slugft2"),
    "Jzz": ("bodyMomentOfInertia_Yaw", "slugft2"),
    "Jxz": ("bodyProductOfInertia_ZX", "slugft2"),
    "Jxy": ("bodyProductOfInertia_XY", "slugft2"),
    "Jyz": ("bodyProductOfInertia_YZ", "slugft2"),
    "dx": ("bodyPositionOfCmWrtMrc_X", "ft"),
    "dy": ("bodyPositionOfCmWrtMrc_Y", "ft"),
    "dz": ("bodyPositionOfCmWrtMrc_Z", "ft"),
}

#: SI value of one DAVE-ML unit (the unit strings of the files read here).
SI_PER_UNIT = {"ft": FT, "ft_s": FT, "ft2": FT * FT, "deg": DEG, "rad_s": 1.0, "nd": 1.0, "pct": 0.01,
               "lbf": LBF, "ftlbf": LBF * FT, "slug": SLUG, "slugft2": SLUG * FT * FT}


@dataclasses.dataclass(frozen=True, eq=False)
class DavemlFunction:
    """A compiled DAVE-ML model with its rlvsim quantity -> varID map (hashable by
    identity, so it is static structure under ``jit``; one per file, cached)."""

    model: Any
    var: dict
    fn: Any

    def __call__(self, inputs: dict) -> dict:
        return self.fn({self.var[k]: v for k, v in inputs.items()})

    def out(self, outputs: dict, key: str):
        return outputs[self.var[key]]


def _bind(path: Path, names: dict, outputs: tuple[str, ...], inputs: tuple[str, ...]) -> DavemlFunction:
    from rlvsim.vehicle.daveml import load_daveml

    model = load_daveml(path)
    var = {}
    for key, (name, unit) in names.items():
        try:
            vid = model.var_id(name)
        except InputError:
            raise InputError(f"{path}: the model has no variable named {name!r} (rlvsim reads its {key} from it); "
                             f"the file's variables: {', '.join(v.name for v in model.variables.values())}") from None
        if model.units(vid) != unit:
            raise InputError(f"{path}: variable {name!r} has units {model.units(vid)!r}; rlvsim converts it from "
                             f"{unit!r} only")
        if key in inputs and vid not in model.inputs:
            raise InputError(f"{path}: variable {name!r} must be an input of the model")
        var[key] = vid
    wanted = [var[k] for k in outputs]
    return DavemlFunction(model=model, var=var, fn=model.compile(variables=wanted))


@functools.lru_cache(maxsize=None)
def aero_function(path: str) -> DavemlFunction:
    return _bind(Path(path), AERO_NAMES, ("chord", "span", "area", "CX", "CY", "CZ", "Cl", "Cm", "Cn"),
                 ("airspeed", "alpha", "beta", "p", "q", "r", "aileron", "elevator", "rudder"))


@functools.lru_cache(maxsize=None)
def propulsion_function(path: str) -> DavemlFunction:
    return _bind(Path(path), PROP_NAMES, ("FX", "FY", "FZ", "L", "M", "N"), ("power", "altitude", "mach"))


@pytree_dataclass
class TableAero:
    """Aerodynamics of a DAVE-ML model (see the module docstring for the conversion).

    ``reference_area`` (m^2), ``span``, ``chord`` (m) are the vehicle file's and equal the
    model's own; ``cm_from_mrc_B`` (m): CM - MRC in body axes.
    """

    reference_area: float
    span: float
    chord: float
    cm_from_mrc_B: jnp.ndarray
    function: DavemlFunction = static_field()

    def coefficients(self, airspeed, alpha, beta, omega_air_B, deflection):
        """(CX, CY, CZ, Cl, Cm, Cn) about the MRC from SI inputs (m/s, rad, rad/s, rad)."""
        f = self.function
        out = f({"airspeed": airspeed / FT, "alpha": alpha / DEG, "beta": beta / DEG,
                 "p": omega_air_B[0], "q": omega_air_B[1], "r": omega_air_B[2],
                 "aileron": deflection[0] / DEG, "elevator": deflection[1] / DEG, "rudder": deflection[2] / DEG})
        return tuple(f.out(out, k) for k in ("CX", "CY", "CZ", "Cl", "Cm", "Cn"))

    def loads(self, v_air_B, omega_air_B, qbar, deflection, mach=None, altitude=None):
        """Force (N) and moment about the CM (N m) in body axes, alpha, beta (rad); the
        F-16 model has no Mach or altitude input (``mach``, ``altitude`` unused)."""
        return body_loads(lambda V, a, b: self.coefficients(V, a, b, omega_air_B, deflection),
                          self.reference_area, self.span, self.chord, self.cm_from_mrc_B, v_air_B, omega_air_B, qbar)


@pytree_dataclass
class TablePropulsion:
    """Propulsion of a DAVE-ML model: throttle 0..1 -> power input 0..100 %."""

    function: DavemlFunction = static_field()

    def loads(self, throttle, altitude, mach):
        """Body force (N) and moment (N m) at ``throttle`` (0..1), altitude (m), Mach."""
        f = self.function
        out = f({"power": 100.0 * throttle, "altitude": altitude / FT, "mach": mach})
        force = jnp.stack([f.out(out, k) for k in ("FX", "FY", "FZ")]) * LBF
        moment = jnp.stack([f.out(out, k) for k in ("L", "M", "N")]) * (LBF * FT)
        return force, moment


def mass_properties(path: Path, inputs: dict[str, float]) -> dict[str, float]:
    """Mass (kg), inertia components (kg m^2) and CM - MRC (m) of a DAVE-ML mass model at
    its constant ``inputs`` (keyed by variable name, in the file's units)."""
    fn = _bind(path, MASS_NAMES, tuple(MASS_NAMES), ())
    model = fn.model
    given = {}
    for name, value in inputs.items():
        try:
            vid = model.var_id(name)
        except InputError:
            raise InputError(f"{path}: daveml.mass_inputs.{name}: not a variable of the model; allowed inputs: "
                             f"{', '.join(model.variables[k].name for k in model.inputs)}") from None
        if vid not in model.inputs:
            raise InputError(f"{path}: daveml.mass_inputs.{name}: not an input of the model; allowed inputs: "
                             f"{', '.join(model.variables[k].name for k in model.inputs)}")
        given[vid] = float(value)
    out = model.evaluate(given, variables=[fn.var[k] for k in MASS_NAMES])
    return {k: float(np.asarray(out[fn.var[k]])) * SI_PER_UNIT[MASS_NAMES[k][1]] for k in MASS_NAMES}


def table_aero(path: Path, geometry, cm_from_mrc_B, source: str) -> TableAero:
    """``TableAero`` of the file at ``path``; the vehicle file's ``geometry`` must equal
    the model's own reference values (1e-9 relative)."""
    fn = aero_function(str(path))
    ref = fn({"airspeed": 100.0, "alpha": 0.0, "beta": 0.0, "p": 0.0, "q": 0.0, "r": 0.0,
              "aileron": 0.0, "elevator": 0.0, "rudder": 0.0})
    for field, key in (("chord", "chord"), ("span", "span"), ("reference_area", "area")):
        theirs = float(np.asarray(fn.out(ref, key))) * SI_PER_UNIT[AERO_NAMES[key][1]]
        ours = getattr(geometry, field)
        if not abs(ours - theirs) <= 1e-9 * abs(theirs):
            raise InputError(f"{source}: geometry.{field}: {ours:.9g} (SI) differs from the aerodynamic model's "
                             f"{AERO_NAMES[key][0]} ({theirs:.9g} SI) in {path}; they must be equal")
    return TableAero(reference_area=geometry.reference_area, span=geometry.span, chord=geometry.chord,
                     cm_from_mrc_B=jnp.asarray(cm_from_mrc_B, dtype=float), function=fn)


def table_propulsion(path: Path) -> TablePropulsion:
    return TablePropulsion(function=propulsion_function(str(path)))

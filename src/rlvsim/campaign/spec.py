"""Campaign files (TOML): a base scenario, controllers, runs, seed, dispersions, faults.

Everything is checked when the file loads: each dispersion's target exists and
applies to the base scenario, its unit belongs to the target's dimension, its
distribution's parameters are consistent, and every value it can produce lies in
the target's allowed range (for a normal distribution: mean +- 6 sigma). A bad file
raises one ``InputError`` naming each offending field (``dispersion[2].unit: ...``).
See docs/campaigns.md for every key; ``rlvsim/campaigns/*.toml`` are examples.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from rlvsim.campaign.targets import TARGETS, targets_text
from rlvsim.config import (
    InputError,
    Strict,
    check_file_reference,
    check_name,
    load_toml,
    quantity,
    resolve_reference,
    resolve_shipped,
    shipped_names,
    show,
    validate,
    whole_multiple,
)
from rlvsim.units import UNITS

#: a normal distribution's support for range checks: mean +- NORMAL_SPAN sigma
NORMAL_SPAN = 6.0
#: the smallest probability mass a truncated normal may keep between its bounds
MIN_TRUNCATED_MASS = 1e-9
#: the most history values a store may hold (runs x controllers x samples x 10 series)
MAX_HISTORY_VALUES = 2_000_000_000


class DistributionSpec(Strict):
    """``uniform`` (low, high), ``normal`` (mean, sigma) or ``truncated_normal``
    (mean, sigma, low, high); every number in ``unit``."""

    distribution: Literal["uniform", "normal", "truncated_normal"]
    unit: str
    low: float | None = None
    high: float | None = None
    mean: float = 0.0
    sigma: float | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _parameters(self):
        d = self.distribution
        needs = {"uniform": ("low", "high"), "normal": ("sigma",), "truncated_normal": ("sigma", "low", "high")}[d]
        for key in needs:
            if getattr(self, key) is None:
                raise ValueError(f"{key}: required for a {d} distribution (it takes {', '.join(needs)})")
        for key in ("low", "high", "sigma"):
            if key not in needs and getattr(self, key) is not None:
                raise ValueError(f"{key}: not a parameter of a {d} distribution (it takes {', '.join(needs)})")
        if d == "uniform" and self.mean != 0.0:
            raise ValueError("mean: not a parameter of a uniform distribution (it takes low, high)")
        for key in ("low", "high", "mean", "sigma"):
            v = getattr(self, key)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{key}: must be finite")
        # what `needs` holds is set (the others None), as checked above
        low, high, sigma = self.low, self.high, self.sigma
        if low is not None and high is not None and not low < high:
            raise ValueError(f"low, high: low must be < high (got {low:g}, {high:g})")
        if d == "truncated_normal" and low is not None and high is not None and sigma is not None:
            from scipy.special import ndtr

            mass = ndtr((high - self.mean) / sigma) - ndtr((low - self.mean) / sigma)
            if not mass > MIN_TRUNCATED_MASS:
                raise ValueError(
                    f"low, high: the bounds keep {mass:.3g} of the normal's probability "
                    f"(mean {self.mean:g}, sigma {sigma:g}); move them closer to the mean"
                )
        return self

    def si(self, dimension: str, field: str) -> tuple[float, dict]:
        """(factor to SI, the parameters in SI); the unit checked against ``dimension``."""
        table = UNITS[dimension]
        if self.unit not in table:
            allowed = ", ".join(f'"{u}"' for u in table)
            raise InputError(f"{field}.unit: {self.unit!r} is not a unit of {dimension} here; allowed: {allowed}")
        k = table[self.unit]
        si = {
            key: (None if getattr(self, key) is None else getattr(self, key) * k)
            for key in ("low", "high", "mean", "sigma")
        }
        bad = [key for key, v in si.items() if v is not None and not math.isfinite(v)]
        if bad:
            raise InputError(
                f"{field}.{bad[0]}: {getattr(self, bad[0]):g} {self.unit} is not finite in SI; allowed: smaller values"
            )
        if si["sigma"] is not None and not si["sigma"] > 0.0:
            raise InputError(
                f"{field}.sigma: {self.sigma:g} {self.unit} is 0 in SI (it underflows); allowed: a larger sigma"
            )
        if si["low"] is not None and not si["low"] < si["high"]:
            raise InputError(
                f"{field}.low, high: {self.low:g}, {self.high:g} {self.unit} are equal in SI; "
                "allowed: low < high by more than the float resolution"
            )
        return k, si

    def support(self) -> tuple[float, float]:
        """The interval the draws lie in (file units; normal: mean +- 6 sigma)."""
        if self.distribution == "normal":
            assert self.sigma is not None  # a normal distribution has one (validated)
            return self.mean - NORMAL_SPAN * self.sigma, self.mean + NORMAL_SPAN * self.sigma
        assert self.low is not None and self.high is not None  # uniform, truncated normal: validated
        return self.low, self.high


class DispersionSpec(DistributionSpec):
    """A dispersed parameter. ``mode``: ``relative`` (value = nominal (1 + draw), draw
    dimensionless, e.g. in ``"percent"``), ``offset`` (value = nominal + draw) or
    ``absolute`` (value = draw); the last two in a unit of the target's dimension."""

    target: str
    mode: Literal["relative", "offset", "absolute"]


class FaultSpec(Strict):
    """An actuator fault: in a fraction ``probability`` of the runs, ``surface`` gets
    stuck in place, or loses effectiveness (keeps a drawn fraction ``effectiveness``
    of its aerodynamic effect), from a drawn ``onset`` time."""

    surface: Literal["aileron", "elevator", "rudder"]
    kind: Literal["stuck", "loss_of_effectiveness"]
    probability: float = Field(default=1.0, gt=0.0, le=1.0)
    onset: DistributionSpec
    effectiveness: DistributionSpec | None = None

    @model_validator(mode="after")
    def _effectiveness(self):
        if self.kind == "loss_of_effectiveness" and self.effectiveness is None:
            raise ValueError("effectiveness: required for a loss_of_effectiveness fault (a distribution in 0..1)")
        if self.kind == "stuck" and self.effectiveness is not None:
            raise ValueError("effectiveness: not used by a stuck fault (the surface keeps its effect)")
        return self


class CampaignInfo(Strict):
    name: str
    description: str = ""
    scenario: str
    controllers: list[str] = ["cafhc"]
    #: a controller flown with other parameters than its scenario section's: the label
    #: ``NAME@TAG`` in ``controllers`` -> the TOML file of its parameters (a tuned section);
    #: relative paths from the campaign file's folder
    controller_params: dict[str, str] = {}
    runs: int = Field(ge=1, le=10_000_000)
    seed: int = Field(ge=0, lt=2**63)
    chunk_size: int = Field(default=64, ge=1, le=65536)
    duration: Annotated[float | None, quantity("time", gt=0, le=1e5)] = None
    #: the runs' arithmetic (``rlvsim.sim.precision``); default the scenario's
    precision: Literal["float64", "float32"] | None = None

    _name = field_validator("name")(check_name)

    _scenario = field_validator("scenario")(check_file_reference("scenario"))


class OutputSection(Strict):
    #: store each run's histories every this many seconds (absent: metrics only)
    history_interval: Annotated[float | None, quantity("time", gt=0, le=1e5)] = None
    #: tracking-error metrics are taken over t >= metrics_start
    metrics_start: Annotated[float, quantity("time", ge=0, le=1e5)] = 2.0


class CriteriaSection(Strict):
    """A run succeeds when it completes and meets every criterion given here."""

    max_abs_error: Annotated[float | None, quantity("angle", gt=0)] = None
    max_rms_error: Annotated[float | None, quantity("angle", gt=0)] = None
    max_abs_deflection: Annotated[float | None, quantity("angle", gt=0)] = None
    max_time_at_limit: Annotated[float | None, quantity("time", ge=0)] = None


#: the parts of a vehicle whose DAVE-ML model a campaign can disperse by its own <uncertainty>
DAVEML_PARTS = ("aerodynamics", "propulsion")


class DavemlUncertaintySection(Strict):
    """Disperse the base vehicle's DAVE-ML models by their own ``<uncertainty>`` elements:
    one draw per uncertain variable of each named model, distributed and correlated as
    the file says (``rlvsim.vehicle.daveml.uncertainty``)."""

    models: list[str]

    @model_validator(mode="after")
    def _models(self):
        if not self.models:
            raise ValueError(f"models: empty; allowed: one or more of {', '.join(DAVEML_PARTS)}")
        for i, m in enumerate(self.models):
            if m not in DAVEML_PARTS:
                extra = (
                    (
                        " (a DAVE-ML mass model is evaluated once, when the vehicle loads: its uncertainty is "
                        "not dispersed per run)"
                    )
                    if m == "mass_properties"
                    else ""
                )
                raise ValueError(
                    f"models[{i}]: {m!r} is not a part a campaign disperses{extra}; allowed: {', '.join(DAVEML_PARTS)}"
                )
        if len(set(self.models)) != len(self.models):
            raise ValueError("models: a model is named twice")
        return self


class CampaignFile(Strict):
    campaign: CampaignInfo
    output: OutputSection = OutputSection()
    criteria: CriteriaSection = CriteriaSection()
    dispersion: list[DispersionSpec] = []
    fault: list[FaultSpec] = []
    daveml_uncertainty: DavemlUncertaintySection | None = None
    #: the base scenario's non-ideal components, replaced (``[realism]`` of a scenario file;
    #: docs/realism.md): each run draws their random numbers from the realism seed plus its
    #: run index
    realism: dict | None = None


class Draw:
    """One random number of a run: a dispersion's draw or a part of a fault."""

    def __init__(
        self,
        name: str,
        unit: str,
        factor: float,
        kind: str,
        params: dict,
        spec=None,
        probability: float = 1.0,
        model=None,
    ):
        self.name = name  # the column name in the store
        self.unit = unit  # the file's unit of the draw
        self.factor = factor  # file unit -> SI
        self.kind = kind  # "uniform", "normal", "truncated_normal", "bernoulli"
        self.params = params  # in SI
        self.spec = spec  # the DispersionSpec (None for fault parts)
        self.probability = probability
        self.model = model  # a DAVE-ML model's draw ("daveml"): the DavemlModel (params: part, varID, pdf)


class Campaign:
    """A validated campaign: its file, its base scenario, and the list of draws."""

    def __init__(self, spec: CampaignFile, raw: dict, base_dir: Path | None, source: str, runs: int | None = None):
        from rlvsim.control.registry import controller_names
        from rlvsim.scenario import load_scenario

        self.spec = spec
        self.raw = raw
        self.source = source
        self.base_dir = base_dir
        c = spec.campaign
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, (int, np.integer))):
            raise InputError(f"--runs: {show(runs)} is not an integer; allowed: 1..10000000")
        self.runs = int(runs) if runs is not None else c.runs
        if not 1 <= self.runs <= 10_000_000:
            raise InputError(f"--runs: {self.runs} is out of range; allowed: 1..10000000")
        scenario_path = resolve_reference(
            c.scenario, base_dir, ("scenarios", "verify/cases"), "scenario", source, "campaign.scenario"
        )
        self.scenario = load_scenario(scenario_path.resolve())  # its own errors name its file
        self.scenario_path = str(Path(self.scenario.source).resolve())
        if c.duration is not None:
            sim = self.scenario.spec.simulation
            k = c.duration / sim.output_interval
            if not whole_multiple(k):
                raise InputError(
                    f"{source}: campaign.duration: must be a whole multiple of the scenario's "
                    f"output interval ({sim.output_interval:g} s)"
                )
            from rlvsim.scenario import MAX_RECORDS, MAX_STEPS

            if c.duration / sim.step > MAX_STEPS or k > MAX_RECORDS:
                raise InputError.at(
                    source,
                    "campaign.duration",
                    f"{c.duration:g} s is {c.duration / sim.step:.3g} "
                    f"steps and {k:.3g} samples of the scenario; allowed: <= {MAX_STEPS:g} steps "
                    f"and <= {MAX_RECORDS:g} samples per run",
                )
            self.scenario = self.scenario.with_duration(c.duration)  # validated again, as a file would be
        if spec.realism is not None:
            self.scenario = self.scenario.with_realism(spec.realism, source, "realism")
        if c.precision is not None:
            self.scenario = self.scenario.with_precision(c.precision)
        from rlvsim.control.registry import is_file_spec
        from rlvsim.control.registry import resolve as _resolve

        known = controller_names()
        for label in c.controller_params:
            if label not in c.controllers:
                raise InputError.at(
                    source,
                    f"campaign.controller_params.{label}",
                    f"names no controller of campaign.controllers; allowed: {', '.join(c.controllers)}",
                )
        self.controller_params = {}
        for label, file in c.controller_params.items():
            if "@" not in label or not label.rsplit("@", 1)[1]:
                raise InputError.at(
                    source,
                    f"campaign.controller_params.{label}",
                    "a controller with its own parameters is labelled NAME@TAG (e.g. ndi@tuned), to stand beside NAME",
                )
            path = Path(file)
            path = path if path.is_absolute() or base_dir is None else base_dir / path
            self.controller_params[label] = str(path.resolve())
        for i, label in enumerate(c.controllers):
            name = self.controller_name(label)
            if is_file_spec(name):  # a user's controller by path: it must load (its own errors name it)
                try:
                    _resolve(name)
                except InputError as err:
                    raise InputError(f"{source}: campaign.controllers[{i}]: {err}") from None
            elif name not in known or name == "none":
                raise InputError(
                    f"{source}: campaign.controllers[{i}]: unknown controller {name!r}; "
                    f"allowed: {', '.join(n for n in known if n != 'none')}, or path/to/file.py:Class"
                )
            if label in self.controller_params:  # the file is read and checked now, not mid-campaign
                from rlvsim.sim.prepare import controller_section

                controller_section(self.scenario, _resolve(name), self.controller_params[label])
        if not c.controllers or len(set(c.controllers)) != len(c.controllers):
            raise InputError(f"{source}: campaign.controllers: give one or more distinct controllers")
        if not self.scenario.has_reference:
            from rlvsim.control.registry import resolve

            tracking = [n for n in c.controllers if getattr(resolve(self.controller_name(n)), "tracks_reference", True)]
            if tracking:
                raise InputError(
                    f"{source}: campaign.scenario: {self.scenario.name!r} has no attitude reference "
                    f"([reference] or [command.*]) for {', '.join(tracking)}; allowed: a scenario with "
                    "one, or controllers that track none (daveml)"
                )
            cr = spec.criteria
            if cr.max_abs_error is not None or cr.max_rms_error is not None:
                raise InputError.at(
                    source,
                    "criteria",
                    "max_abs_error and max_rms_error judge the attitude "
                    "tracking error, which a scenario without an attitude reference has not; "
                    "allowed: max_abs_deflection, max_time_at_limit",
                )
        out = spec.output
        sim = self.scenario.spec.simulation
        if out.history_interval is not None:
            k = out.history_interval / sim.output_interval
            if not whole_multiple(k):
                raise InputError(
                    f"{source}: output.history_interval: must be a whole multiple of the scenario's "
                    f"output interval ({sim.output_interval:g} s)"
                )
            if out.history_interval > sim.duration:
                raise InputError.at(
                    source,
                    "output.history_interval",
                    f"{out.history_interval:g} s is longer than the run ({sim.duration:g} s); allowed: <= the duration",
                )
            values = self.runs * len(c.controllers) * (sim.duration / out.history_interval + 1) * 10
            if values > MAX_HISTORY_VALUES:
                raise InputError.at(
                    source,
                    "output.history_interval",
                    f"the store would hold {values:.3g} history "
                    f"values; allowed: <= {MAX_HISTORY_VALUES:.3g} (a longer interval, fewer "
                    "runs, or --metrics-only)",
                )
        if not out.metrics_start < sim.duration:
            raise InputError.at(
                source,
                "output.metrics_start",
                f"{out.metrics_start:g} s is not inside the run "
                f"(0..{sim.duration:g} s): every metric would be NaN; allowed: "
                f"0 <= metrics_start < the duration",
            )
        self.draws: list[Draw] = []
        self._check_dispersions()
        self._check_faults()
        self._check_daveml_uncertainty()

    # ------------------------------------------------------------------ checks
    def _check_dispersions(self):
        from rlvsim.campaign.targets import base_inputs

        base = base_inputs(self.scenario, with_perturbation=True)
        seen = set()
        initial = self.scenario.spec.initial
        for i, d in enumerate(self.spec.dispersion):
            field = f"{self.source}: dispersion[{i}]"
            if d.target not in TARGETS:
                raise InputError(f"{field}.target: unknown target {d.target!r}; allowed: {targets_text()}")
            if d.target in seen:
                raise InputError(f"{field}.target: {d.target!r} is dispersed twice")
            seen.add(d.target)
            t = TARGETS[d.target]
            if (
                d.target == "initial.mach"
                and initial.mach is None
                or d.target == "initial.airspeed"
                and initial.airspeed is None
            ):
                given = "mach" if initial.mach is not None else "airspeed" if initial.airspeed is not None else None
                hint = f"; disperse initial.{given}" if given else ""
                raise InputError(
                    f"{field}.target: the base scenario does not give its speed as {d.target.split('.')[1]}{hint}"
                )
            dimension = "dimensionless" if d.mode == "relative" else t.dimension
            factor, si = d.si(dimension, field)
            nominal = float(np.asarray(t.get(base)))
            if d.mode == "relative" and nominal == 0.0:
                raise InputError(
                    f"{field}.mode: {d.target} is 0 in the base scenario, so a relative dispersion "
                    'would not change it; use mode = "offset"'
                )
            with np.errstate(over="ignore", invalid="ignore"):
                lo, hi = (v * factor for v in d.support())
                ends = [self._value(d.mode, nominal, lo), self._value(d.mode, nominal, hi)]
            vmin, vmax = min(ends), max(ends)
            if not (math.isfinite(vmin) and math.isfinite(vmax)):
                raise InputError(
                    f"{field}: {d.target} would reach {vmin:.6g}..{vmax:.6g} (SI); allowed: finite "
                    "values (smaller parameters)"
                )
            if vmin < t.low or vmax > t.high or (t.low_open and vmin <= t.low):
                span = "mean +- 6 sigma" if d.distribution == "normal" else "low..high"
                low = f"> {t.low:.6g}" if t.low_open and t.high == math.inf else f"{t.low:.6g}..{t.high:.6g}"
                raise InputError(
                    f"{field}: {d.target} would reach {vmin:.6g}..{vmax:.6g} (SI, over {span}); allowed: "
                    f"{low}" + ("; use a truncated_normal" if d.distribution == "normal" else "")
                )
            self.draws.append(Draw(d.target, d.unit, factor, d.distribution, si, spec=d))
        self._check_inertia(base)

    @staticmethod
    def _value(mode, nominal, draw):
        return nominal * (1.0 + draw) if mode == "relative" else nominal + draw if mode == "offset" else draw

    def _check_inertia(self, base):
        """Every corner of the dispersed inertia components gives a physical tensor."""
        names = ("vehicle.mass.Jxx", "vehicle.mass.Jyy", "vehicle.mass.Jzz", "vehicle.mass.Jxz")
        ranges = []
        for name in names:
            t = TARGETS[name]
            nominal = float(np.asarray(t.get(base)))
            d = next((x for x in self.spec.dispersion if x.target == name), None)
            if d is None:
                ranges.append((nominal,))
            else:
                factor = UNITS["dimensionless" if d.mode == "relative" else t.dimension][d.unit]
                ranges.append(tuple(self._value(d.mode, nominal, v * factor) for v in d.support()))
        import itertools

        from rlvsim.vehicle.model import inertia_problem

        J0 = np.asarray(base.plant.vehicle.mass.inertia, dtype=float)
        for Jxx, Jyy, Jzz, Jxz in itertools.product(*ranges):
            J = J0.copy()
            J[0, 0], J[1, 1], J[2, 2] = Jxx, Jyy, Jzz
            J[0, 2] = J[2, 0] = -Jxz
            problem = inertia_problem(J)
            if problem is not None:
                raise InputError(
                    f"{self.source}: dispersion of vehicle.mass.Jxx..Jxz: at Jxx={Jxx:.6g}, Jyy={Jyy:.6g}, "
                    f"Jzz={Jzz:.6g}, Jxz={Jxz:.6g} kg*m2 the inertia tensor is not physical ({problem}); "
                    "allowed: narrower dispersions"
                )

    def _check_faults(self):
        realism = self.scenario.spec.realism
        if self.spec.fault and realism is not None and getattr(realism, "faults", None):
            raise InputError.at(
                self.source,
                "fault",
                "the base scenario's [[realism.faults]] fix its actuator "
                "faults already; allowed: faults from one of the two (the campaign's drawn "
                "[[fault]] or the scenario's stated [[realism.faults]])",
            )
        surfaces = set()
        for i, f in enumerate(self.spec.fault):
            field = f"{self.source}: fault[{i}]"
            if f.surface in surfaces:
                raise InputError(f"{field}.surface: {f.surface} has a fault already (one per surface)")
            surfaces.add(f.surface)
            if self.scenario.vehicle.actuators is None:
                raise InputError(f"{field}: the base vehicle has no actuators")
            self.draws.append(Draw(f"fault.{f.surface}.active", "1", 1.0, "bernoulli", {}, probability=f.probability))
            factor, si = f.onset.si("time", f"{field}.onset")
            lo, hi = (v * factor for v in f.onset.support())
            if lo < 0.0 and f.onset.distribution != "normal":
                raise InputError(f"{field}.onset: the onset can be {lo:g} s; allowed: >= 0 s")
            self.draws.append(Draw(f"fault.{f.surface}.onset", f.onset.unit, factor, f.onset.distribution, si))
            if f.effectiveness is not None:
                factor, si = f.effectiveness.si("dimensionless", f"{field}.effectiveness")
                lo, hi = (v * factor for v in f.effectiveness.support())
                if lo < 0.0 or hi > 1.0:
                    raise InputError(
                        f"{field}.effectiveness: draws would reach {lo:g}..{hi:g}; allowed: 0..1 "
                        "(use uniform or truncated_normal bounds inside 0..1)"
                    )
                self.draws.append(
                    Draw(
                        f"fault.{f.surface}.effectiveness",
                        f.effectiveness.unit,
                        factor,
                        f.effectiveness.distribution,
                        si,
                    )
                )

    def _check_daveml_uncertainty(self):
        """One draw per uncertain variable of each named DAVE-ML model, after every other
        draw (so the draws of campaigns without the section are unchanged)."""
        sec = self.spec.daveml_uncertainty
        if sec is None:
            return
        for i, part in enumerate(sec.models):
            field = f"daveml_uncertainty.models[{i}]"
            model = daveml_model_of(self.scenario.vehicle, part)
            if model is None:
                raise InputError.at(
                    self.source,
                    field,
                    f"the base vehicle {self.scenario.vehicle_name!r} has no "
                    f"DAVE-ML {part} model; allowed: a part the vehicle file takes from DAVE-ML "
                    "([daveml] aerodynamics, propulsion)",
                )
            if not model.uncertainties:
                raise InputError.at(
                    self.source,
                    field,
                    f"the {part} model {model.file} has no <uncertainty> element; allowed: a model with one or more",
                )
            for var_id, unc in model.uncertainties.items():
                self.draws.append(
                    Draw(
                        f"daveml.{part}.{var_id}",
                        "1",
                        1.0,
                        "daveml",
                        {"part": part, "var": var_id, "pdf": unc.pdf},
                        model=model,
                    )
                )

    @property
    def daveml_parts(self) -> list[str]:
        sec = self.spec.daveml_uncertainty
        return [] if sec is None else list(sec.models)

    # ------------------------------------------------------------------ identity
    @property
    def name(self) -> str:
        return self.spec.campaign.name

    @property
    def controllers(self) -> list[str]:
        return list(self.spec.campaign.controllers)

    def controller_name(self, label: str) -> str:
        """The controller a label of ``controllers`` flies (``NAME@TAG`` of
        ``controller_params`` -> ``NAME``; any other label is the controller)."""
        from rlvsim.control.registry import labelled

        return labelled(label, self.spec.campaign.controller_params)

    def parameters_of(self, label: str):
        """The parameter file a label flies with (``controller_params``), or None: its
        scenario's section."""
        return self.controller_params.get(label)

    @property
    def draw_names(self) -> list[str]:
        return [d.name for d in self.draws]

    def fingerprint(self) -> dict:
        """What makes two campaigns the same campaign (for resuming a store). Fields added
        to the schemas since the store format (``ADDED_FIELDS``) count only where they are
        not at their default: a store made before they existed resumes."""
        return {
            "file": _without_added(self.spec.model_dump(mode="json")),
            "runs": self.runs,
            "scenario": _without_added(self.scenario.spec.model_dump(mode="json")),
        }

    def fingerprint_hash(self) -> str:
        text = json.dumps(self.fingerprint(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_payload(self) -> dict:
        """A JSON-able description from which ``campaign_from_payload`` rebuilds the campaign
        (workers, replay)."""
        return {
            "raw": self.raw,
            "base_dir": None if self.base_dir is None else str(self.base_dir),
            "source": self.source,
            "runs": self.runs,
        }


#: fields added to the input schemas since the store format, by section, with their
#: defaults: at the default they are left out of a campaign's fingerprint
ADDED_FIELDS: dict[str, dict[str, Any]] = {
    "realism": {"off": []},
    "campaign": {"precision": None},
    "simulation": {"precision": "float64"},
}


def _without_added(dump):
    """``dump`` (a model's JSON dump) without the ``ADDED_FIELDS`` that are at their default."""
    if isinstance(dump, dict):
        out = {}
        for k, v in dump.items():
            v = _without_added(v)
            if k in ADDED_FIELDS and isinstance(v, dict):
                v = {f: x for f, x in v.items() if not (f in ADDED_FIELDS[k] and x == ADDED_FIELDS[k][f])}
            out[k] = v
        return out
    if isinstance(dump, list):
        return [_without_added(v) for v in dump]
    return dump


def daveml_model_of(vehicle, part: str):
    """The ``DavemlModel`` of a vehicle's ``part`` (aerodynamics, propulsion), or None where
    that part is not a DAVE-ML model."""
    from rlvsim.vehicle.daveml_vehicle import TableAero, TablePropulsion

    obj = vehicle.aero if part == "aerodynamics" else vehicle.propulsion
    return obj.function.model if isinstance(obj, (TableAero, TablePropulsion)) else None


def campaign_from_dict(
    data: dict, base_dir: Path | None = None, source: str = "campaign", runs: int | None = None
) -> Campaign:
    return Campaign(validate(CampaignFile, data, source), data, base_dir=base_dir, source=source, runs=runs)


def campaign_from_payload(payload: dict) -> Campaign:
    base = payload["base_dir"]
    return campaign_from_dict(
        payload["raw"], base_dir=None if base is None else Path(base), source=payload["source"], runs=payload["runs"]
    )


def shipped_campaigns() -> list[str]:
    return shipped_names("campaigns")


def resolve_campaign_path(name_or_path: str | Path) -> Path:
    return resolve_shipped(name_or_path, ("campaigns",), "campaign")


def load_campaign(
    name_or_path: str | Path, runs: int | None = None, metrics_only: bool = False, precision: str | None = None
) -> Campaign:
    """Load and check a campaign file (a path, or a shipped name such as ``case2_dispersed``).

    ``runs`` overrides the file's number of runs; ``metrics_only`` drops its histories;
    ``precision`` overrides ``campaign.precision`` (validated as the file's would be)."""
    path = resolve_campaign_path(name_or_path)
    data = load_toml(path)
    if metrics_only and isinstance(data.get("output"), dict):
        data = {**data, "output": {k: v for k, v in data["output"].items() if k != "history_interval"}}
    if precision is not None and isinstance(data.get("campaign"), dict):
        data = {**data, "campaign": {**data["campaign"], "precision": precision}}
    return campaign_from_dict(data, base_dir=path.parent.resolve(), source=str(path), runs=runs)

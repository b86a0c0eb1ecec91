"""A tuning problem: a controller's tunable parameters in, one differentiable cost out.

``TuningProblem(scenarios, controller)`` prepares each scenario's closed loop once
(``rlvsim.sim.prepare.prepare``; checkpointed where the gradient is taken in reverse mode)
and its ``DesignContext``,
and gathers the controller's tunable fields (``rlvsim.control.tunable``). Its cost is a
function of one vector ``z``, the unbounded coordinates of every tunable component in
the order of the fields: ``z`` gives the fields' values, the controller's ``build``
traced in those values gives its numbers, each scenario's loop flies with them, and the
run's terms (``rlvsim.tune.costs``) are weighed and summed over the scenarios. Its
gradient (``value_and_grad``) is taken in forward mode for a few coordinates (one tangent
per coordinate carried through the flight: no checkpoints, and the program compiles in
about 2-3 times the forward loop's time) and in reverse mode for many (the adjoint of the
whole flight through the checkpointed loop: its cost does not grow with the number of
coordinates, its program compiles in 6-10 times the loop's); ``gradient="auto"`` chooses
by ``FORWARD_UP_TO`` (docs/tuning.md, "Forward or reverse mode").

With ``dispersion`` (a campaign's ``[[dispersion]]`` and ``[[fault]]`` tables, or a
campaign file whose tables are taken), each scenario is flown ``runs`` times, run ``k``
with campaign run ``first_run + k``'s draws (``rlvsim.campaign.draws``: a function of the
seed and the run index alone, so runs ``first_run + runs`` onwards are held out from
tuning) under ``vmap``, and the runs' costs are reduced to one: ``mean`` (the expected
cost), or ``softmax``, ``T log(mean(exp(c / T)))`` with ``T = temperature`` times the
runs' mean cost (so that the reduction does not depend on the cost's scale), which leans
towards the worst run as ``temperature`` falls and tends to the mean as it grows.

A run that fails (its status not 0: it left the envelope, diverged, hit the ground) adds
``failure_penalty`` times the part of the metrics window it did not fly; that term has no
gradient (the failure time moves in jumps of the output interval), so it steers the
derivative-free methods and rejects a step of the gradient methods, not the gradient.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import jax
import jax.numpy as jnp
import numpy as np

from rlvsim._pytree import replace
from rlvsim.config import InputError
from rlvsim.control.tunable import TunableField, build_traced, controller_tunables
from rlvsim.scenario import Scenario, load_scenario
from rlvsim.sim.closed_loop import ClosedLoop, run
from rlvsim.tune.costs import CostWeights, Window, run_terms, weighted

#: the cost of a run that fails at the start of its metrics window (per unit of the cost)
FAILURE_PENALTY = 1e4


REDUCTIONS = ("mean", "softmax")

#: how the gradient is computed: forward mode (``jax.jacfwd``: the flight once, with one
#: tangent per coordinate), reverse mode (``jax.grad`` through the checkpointed loop), or
#: ``auto``: forward up to ``FORWARD_UP_TO`` coordinates, reverse above (docs/tuning.md)
GRADIENTS = ("auto", "forward", "reverse")
FORWARD_UP_TO = 16


@dataclasses.dataclass(frozen=True)
class _Case:
    scenario: Scenario
    loop: ClosedLoop
    section: Any
    ctx: Any
    window: Window
    limit: np.ndarray
    rate_limit: np.ndarray
    #: dispersed runs: the campaign, the runs' draws (SI) and indices, the base inputs
    campaign: Any = None
    draws: Any = None
    run_indices: Any = None
    base: Any = None
    own_start: bool = True


def _dispersion_tables(dispersion: Any) -> dict[str, Any]:
    from rlvsim.config import load_toml

    if isinstance(dispersion, (str, Path)):
        data = load_toml(dispersion)
        return {k: data[k] for k in ("dispersion", "fault") if k in data}
    if isinstance(dispersion, Mapping):
        return {k: list(v) for k, v in dispersion.items() if k in ("dispersion", "fault")}
    return {"dispersion": list(dispersion)}


def record_times(loop: ClosedLoop) -> np.ndarray:
    """The times (s) of a run's records, known before it flies: one per output interval
    and the end."""
    s = loop.spec
    return loop.t0 + np.arange(s.n_blocks + 1) * s.save_every * s.dt_sample


class TuningProblem:
    """``controller``'s tunable fields (``params``: a subset by name; default every one)
    over ``scenarios``. ``parameters``: the controller's section to start from (a dict or a
    TOML file) instead of each scenario's ``[controllers.<name>]``; ``weights``: the cost
    terms' weights (``CostWeights``); ``metrics_start``: the window's start (s; default the
    run's start)."""

    def __init__(
        self,
        scenarios: Sequence[str | Path | Scenario],
        controller: str | type,
        params: Sequence[str] | None = None,
        parameters: Mapping[str, Any] | str | Path | None = None,
        weights: Mapping[str, float] | CostWeights | None = None,
        metrics_start: float | None = None,
        failure_penalty: float = FAILURE_PENALTY,
        dispersion: Any = None,
        runs: int = 1,
        first_run: int = 0,
        seed: int = 0,
        reduction: str = "mean",
        temperature: float = 0.5,
        gradient: str = "auto",
    ) -> None:
        from rlvsim.control.registry import resolve
        from rlvsim.sim.prepare import controller_section, design_context, prepare

        if not scenarios:
            raise InputError("tune: no scenario given; allowed: one or more shipped names or TOML paths")
        self.spec = controller
        self.cls: Any = cast(Any, resolve(controller))
        self.name = getattr(self.cls, "name", None) or self.cls.__name__
        fields = controller_tunables(self.cls)
        if not fields:
            raise InputError(f"tune: controller {self.name!r} has no tunable parameters (rlvsim.control.tunable)")
        if params is not None:
            known = {f.name: f for f in fields}
            unknown = [p for p in params if p not in known]
            if unknown or not params:
                raise InputError(
                    f"tune: --params: {', '.join(unknown) or '(none)'} not tunable for {self.name!r}; "
                    f"allowed: {', '.join(known)}"
                )
            fields = [known[p] for p in params]
        self.fields: list[TunableField] = fields
        self.sizes = [f.size or 1 for f in self.fields]
        if gradient not in GRADIENTS:
            raise InputError(f"tune: gradient {gradient!r}; allowed: {', '.join(GRADIENTS)}")
        if gradient == "auto":
            gradient = "forward" if sum(self.sizes) <= FORWARD_UP_TO else "reverse"
        #: ``forward`` or ``reverse``: how ``value_and_grad`` differentiates the cost
        self.gradient: str = gradient
        if reduction not in REDUCTIONS:
            raise InputError(f"tune: reduction {reduction!r}; allowed: {', '.join(REDUCTIONS)}")
        if not (isinstance(runs, int) and runs >= 1):
            raise InputError(f"tune: runs {runs!r}; allowed: a whole number >= 1")
        if not temperature > 0:
            raise InputError(f"tune: temperature {temperature!r}; allowed: a number > 0")
        self.reduction, self.temperature = reduction, float(temperature)
        self.runs, self.first_run, self.seed = runs, int(first_run), int(seed)
        tables = _dispersion_tables(dispersion) if dispersion is not None else None
        self.weights = weights if isinstance(weights, CostWeights) else CostWeights.of(weights)
        self.failure_penalty = float(failure_penalty)
        self.cases: list[_Case] = []
        for sc in scenarios:
            scenario = sc if isinstance(sc, Scenario) else load_scenario(sc)
            dispersed = self._dispersed(scenario, tables) if tables is not None else {}
            scenario = dispersed.get("scenario", scenario)
            # reverse mode stores the carry at checkpoints only; forward mode needs none
            loop = prepare(scenario, self.cls, parameters, checkpoint=self.gradient == "reverse")
            section = controller_section(scenario, self.cls, parameters)
            ctx = design_context(scenario, 1.0 / scenario.spec.controller.sample_rate)
            act = loop.plant.vehicle.actuators
            start = metrics_start if metrics_start is not None else float(loop.t0)
            self.cases.append(
                _Case(
                    scenario=scenario,
                    loop=replace(loop, meta=None),
                    section=section,
                    ctx=ctx,
                    window=Window.of(record_times(loop), start),
                    limit=np.asarray(act.position_limit, dtype=float),
                    rate_limit=np.asarray(act.rate_limit, dtype=float),
                    **self._runs_of(dispersed, loop),
                )
            )

    def _dispersed(self, scenario: Scenario, tables: dict[str, Any]) -> dict[str, Any]:
        """The campaign of ``scenario`` with the dispersion's tables, and its runs' draws."""
        from rlvsim.campaign.draws import draws_si
        from rlvsim.campaign.spec import campaign_from_dict

        sim = scenario.spec.simulation
        data = {
            "campaign": {
                "name": f"tune-{scenario.name}",
                "scenario": str(Path(scenario.source).resolve()),
                # checked by the campaign as one it would fly; tuning flies its own loop
                "controllers": [self.spec if isinstance(self.spec, str) else "none"],
                "runs": self.first_run + self.runs,
                "seed": self.seed,
                "duration": {"value": float(sim.duration), "unit": "s"},
            },
            # the campaign's own metrics are not used (the cost has its window)
            "output": {"metrics_start": {"value": 0.0, "unit": "s"}},
            **tables,
        }
        campaign = campaign_from_dict(data, source=f"tune: dispersion of {scenario.name}")
        indices = np.arange(self.first_run, self.first_run + self.runs)
        return {
            "scenario": campaign.scenario,
            "campaign": campaign,
            "draws": draws_si(campaign, indices),
            "run_indices": indices,
        }

    @staticmethod
    def _runs_of(dispersed: dict[str, Any], loop: ClosedLoop) -> dict[str, Any]:
        """The dispersed runs' fields of a case (none without a dispersion)."""
        if not dispersed:
            return {}
        from rlvsim.campaign.kernel import _disperses_initial, _needs_perturbation, base_inputs

        campaign = dispersed["campaign"]
        return {
            "campaign": campaign,
            "draws": dispersed["draws"],
            "run_indices": dispersed["run_indices"],
            "base": base_inputs(campaign.scenario, with_perturbation=_needs_perturbation(campaign), plant=loop.plant),
            "own_start": not _disperses_initial(campaign),
        }

    # ------------------------------------------------------------------ coordinates
    def initial(self) -> np.ndarray:
        """The coordinates of the first scenario's section (the values tuning starts from)."""
        section = self.cases[0].section
        out = []
        for f in self.fields:
            try:
                out.append(np.atleast_1d(f.tunable.to_coordinate(getattr(section, f.name))))
            except ValueError as exc:
                t = f.tunable
                raise InputError(
                    f"{self.cases[0].scenario.source}: controllers.{self.name}.{f.name}: {exc} (SI); allowed for "
                    f"tuning: values strictly between {t.lower:g} and {t.upper:g}, or leave it out with --params"
                ) from None
        return np.concatenate(out)

    def values(self, z: Any) -> dict[str, Any]:
        """The fields' values (SI) of the coordinates ``z``: arrays of their size, or scalars."""
        out, i = {}, 0
        for f, n in zip(self.fields, self.sizes, strict=True):
            v = f.tunable.from_coordinate(z[i : i + n])
            out[f.name] = v if f.size else v[0]
            i += n
        return out

    def section(self, z: Any) -> Any:
        """The controller's section with the values of ``z``, validated (host side)."""
        from rlvsim.control.tunable import section_table

        values = {k: np.asarray(v, dtype=float) for k, v in self.values(jnp.asarray(z)).items()}
        base = section_table(self.cases[0].section)
        for f in self.fields:
            v = values[f.name]
            base[f.name] = {"value": v.tolist() if f.size else float(v), "unit": base[f.name]["unit"]}
        return type(self.cases[0].section).model_validate(base)

    # ------------------------------------------------------------------ the cost
    def _cparams(self, case: _Case, values: Mapping[str, Any]) -> Any:
        return build_traced(self.cls, case.section, values, case.ctx)

    def _terms(self, case: _Case, loop: ClosedLoop) -> dict[str, Any]:
        rec = run(loop)
        terms = run_terms(
            case.window, rec.info["error"], rec.plant_input.deflection_command, case.limit, case.rate_limit
        )
        return {**terms, "status": rec.status, "t_fail": rec.t_fail}

    def case_terms(self, z: Any) -> list[dict[str, Any]]:
        """Each scenario's terms (``costs.TERMS``), ``status`` and ``t_fail`` at ``z``: scalars,
        or one per run (``runs``) with a dispersion."""
        from rlvsim.campaign.kernel import run_loop_of

        values = self.values(z)
        out = []
        for case in self.cases:
            loop = replace(case.loop, cparams=self._cparams(case, values))
            if case.campaign is None:
                out.append(self._terms(case, loop))
                continue

            def one(draw: Any, index: Any, case: _Case = case, loop: ClosedLoop = loop) -> dict[str, Any]:
                flown, _ = run_loop_of(case.campaign, loop, case.base, draw, index, case.own_start)
                return self._terms(case, flown)

            out.append(jax.vmap(one)(jnp.asarray(case.draws), jnp.asarray(case.run_indices)))
        return out

    def run_costs(self, z: Any, case_terms: list[dict[str, Any]] | None = None) -> list[Any]:
        """Each scenario's run costs at ``z`` (a scalar, or one per run), failure penalty
        included; from ``case_terms`` (``case_terms(z)``) where they are at hand."""
        out = []
        for case, terms in zip(self.cases, self.case_terms(z) if case_terms is None else case_terms, strict=True):
            win = case.window
            lost = jnp.clip((win.b - jax.lax.stop_gradient(terms["t_fail"])) / (win.b - win.a), 0.0, 1.0)
            failed = jnp.where(terms["status"] != 0, self.failure_penalty * lost, 0.0)
            out.append(weighted(terms, self.weights) + failed)
        return out

    def reduce(self, costs_of_runs: Any) -> Any:
        """The runs' costs reduced to one (``reduction``)."""
        c = jnp.atleast_1d(costs_of_runs)
        if self.reduction == "mean":
            return jnp.mean(c)
        T = self.temperature * jnp.maximum(jnp.mean(c), 1e-300)
        m = jax.lax.stop_gradient(jnp.max(c))  # the value does not depend on m: a shift for range
        return m + T * jnp.log(jnp.mean(jnp.exp((c - m) / T)))

    def value_and_grad(self, z: Any) -> tuple[Any, Any]:
        """The cost at ``z`` and its gradient, by ``self.gradient``'s mode: ``forward``
        flies each run once carrying one tangent per coordinate of ``z`` (``jax.jacfwd``;
        no residuals stored: its memory grows only with the records' tangents), ``reverse`` flies it
        and its adjoint (``jax.grad`` through the checkpointed loop). The two agree to
        rounding (tests/test_tune.py)."""
        if self.gradient == "reverse":
            return jax.value_and_grad(self.cost)(z)

        def both(z: Any) -> tuple[Any, Any]:
            value = self.cost(z)
            return value, value

        grad, value = jax.jacfwd(both, has_aux=True)(z)
        return value, grad

    @functools.cached_property
    def compiled(self) -> tuple[Any, Any]:
        """``(jit(cost), jit(value_and_grad))``, shared by every method run on the problem."""
        return jax.jit(self.cost), jax.jit(self.value_and_grad)

    def cost(self, z: Any) -> Any:
        """The cost at ``z``: each scenario's runs reduced, summed over the scenarios
        (differentiable)."""
        total: Any = 0.0
        for c in self.run_costs(z):
            total = total + self.reduce(c)
        return total

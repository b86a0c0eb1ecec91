"""A tuning problem: a controller's tunable parameters in, one differentiable cost out.

``TuningProblem(scenarios, controller)`` prepares each scenario's closed loop once
(``rlvsim.sim.prepare.prepare``, checkpointed for reverse mode) and its ``DesignContext``,
and gathers the controller's tunable fields (``rlvsim.control.tunable``). Its cost is a
function of one vector ``z``, the unbounded coordinates of every tunable component in
the order of the fields: ``z`` gives the fields' values, the controller's ``build``
traced in those values gives its numbers, each scenario's loop flies with them, and the
run's terms (``rlvsim.tune.costs``) are weighed and summed over the scenarios. ``jax.grad``
of it is the adjoint of the whole flight.

A run that fails (its status not 0: it left the envelope, diverged, hit the ground) adds
``failure_penalty`` times the part of the metrics window it did not fly; that term has no
gradient (the failure time moves in jumps of the output interval), so it steers the
derivative-free methods and rejects a step of the gradient methods, not the gradient.
"""

from __future__ import annotations

import dataclasses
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


@dataclasses.dataclass(frozen=True)
class _Case:
    scenario: Scenario
    loop: ClosedLoop
    section: Any
    ctx: Any
    window: Window
    limit: np.ndarray
    rate_limit: np.ndarray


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
    ) -> None:
        from rlvsim.control.registry import resolve
        from rlvsim.sim.prepare import controller_section, design_context, prepare

        if not scenarios:
            raise InputError("tune: no scenario given; allowed: one or more shipped names or TOML paths")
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
        self.weights = weights if isinstance(weights, CostWeights) else CostWeights.of(weights)
        self.failure_penalty = float(failure_penalty)
        self.cases: list[_Case] = []
        for sc in scenarios:
            scenario = sc if isinstance(sc, Scenario) else load_scenario(sc)
            loop = prepare(scenario, self.cls, parameters, checkpoint=True)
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
                )
            )
        self.sizes = [f.size or 1 for f in self.fields]

    # ------------------------------------------------------------------ coordinates
    def initial(self) -> np.ndarray:
        """The coordinates of the first scenario's section (the values tuning starts from)."""
        section = self.cases[0].section
        return np.concatenate([np.atleast_1d(f.tunable.to_coordinate(getattr(section, f.name))) for f in self.fields])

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

    def case_terms(self, z: Any) -> list[dict[str, Any]]:
        """Each scenario's terms (``costs.TERMS``) and its ``status`` and ``t_fail`` at ``z``."""
        values = self.values(z)
        out = []
        for case in self.cases:
            rec = run(replace(case.loop, cparams=self._cparams(case, values)))
            terms = run_terms(
                case.window, rec.info["error"], rec.plant_input.deflection_command, case.limit, case.rate_limit
            )
            out.append({**terms, "status": rec.status, "t_fail": rec.t_fail})
        return out

    def cost(self, z: Any) -> Any:
        """The weighted cost at ``z``, summed over the scenarios (differentiable)."""
        total: Any = 0.0
        for case, terms in zip(self.cases, self.case_terms(z), strict=True):
            win = case.window
            lost = jnp.clip((win.b - jax.lax.stop_gradient(terms["t_fail"])) / (win.b - win.a), 0.0, 1.0)
            failed = jnp.where(terms["status"] != 0, self.failure_penalty * lost, 0.0)
            total = total + weighted(terms, self.weights) + failed
        return total

"""Evaluation suites (TOML): scenarios at realism levels, Monte Carlo entries, pass criteria,
the weights of an overall score.

A suite file holds:

* ``[suite]``: its name, the seed, the runs of each entry (``--runs`` replaces it), the
  start of the tracking-error window (``metrics_start``, after settling), the arithmetic
  of every case (``precision``: ``float64`` or ``float32``; ``--precision`` replaces it;
  refused on a round Earth, naming the entry);
* ``[levels.<name>]``: named bundles of non-ideal components, each a scenario's
  ``[realism]`` table (``rlvsim.realism``; docs/realism.md); an empty table is the ideal
  flight. ``include = ["flight"]`` starts a level from others (later keys win);
* ``[criteria]``: what a run must meet to pass; it must complete (status 0) whatever is
  given, then: ``max_error`` (max |attitude error| over ``t >= metrics_start``, every
  channel), ``max_command`` (max |commanded deflection|), ``max_time_command_beyond_limit``
  (the time the command is beyond a surface's position limit), ``max_time_at_rate_limit``,
  ``max_total_variation`` (of the commanded deflection);
* ``[score.weights]``: the weights of the overall score (``rlvsim.analysis.scorecard``);
* ``[[entry]]``: a scenario (shipped name or path relative to the suite file), the levels
  it is flown at, and optionally dispersions (the campaign files' ``[[dispersion]]``
  syntax), ``runs``, ``duration``, ``metrics_start``. An entry at a level is one campaign:
  ``entry_campaign`` builds it, and the campaign machinery runs it (batched, Dask,
  resumable store).

Everything is checked when the file loads, each problem named by its field
(``entry[3].levels[1]: ...``). See docs/evaluate.md; ``rlvsim/suites/*.toml`` ship.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from rlvsim.campaign.spec import DispersionSpec, campaign_from_dict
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
    validate,
)

#: the score's terms besides the pass rate: term -> (per-run metric of
#: ``rlvsim.analysis.scorecard``, percentile over the runs, the criterion it is scored against)
TERMS = {
    "error_p95": ("error_deg", 95, "max_error"),
    "command_p95": ("command_deg", 95, "max_command"),
    "command_beyond_limit_p95": ("command_beyond_limit_s", 95, "max_time_command_beyond_limit"),
    "time_at_rate_limit_p95": ("time_at_rate_limit_s", 95, "max_time_at_rate_limit"),
    "total_variation_p50": ("total_variation_deg", 50, "max_total_variation"),
}
SCORE_TERMS = ("pass_rate", *TERMS)


class SuiteInfo(Strict):
    name: str
    description: str = ""
    seed: int = Field(ge=0, lt=2**63)
    runs: int = Field(default=100, ge=1, le=1_000_000)
    metrics_start: Annotated[float, quantity("time", ge=0, le=1e5)] = 2.0
    chunk_size: int = Field(default=64, ge=1, le=65536)
    #: the entries whose realistic levels are flown again with one component off at a time
    #: (default: every entry flown at ``ideal`` and another level)
    ablation_entries: list[str] | None = None
    #: the levels so flown again (default: every level with components)
    ablation_levels: list[str] | None = None
    #: the runs of each ablation (default: the case's)
    ablation_runs: int | None = Field(default=None, ge=1, le=1_000_000)
    #: store each run's histories every this many seconds, for the report's envelopes
    history_interval: Annotated[float | None, quantity("time", gt=0, le=1e5)] = None
    #: the arithmetic of every case (``rlvsim.sim.precision``; docs/precision.md); default
    #: each entry's scenario's
    precision: Literal["float64", "float32"] | None = None

    _name = field_validator("name")(check_name)


class SuiteCriteria(Strict):
    """A run passes when it completes and meets every criterion given."""

    max_error: Annotated[float | None, quantity("angle", gt=0)] = None
    max_command: Annotated[float | None, quantity("angle", gt=0)] = None
    max_time_command_beyond_limit: Annotated[float | None, quantity("time", gt=0)] = None
    max_time_at_rate_limit: Annotated[float | None, quantity("time", gt=0)] = None
    max_total_variation: Annotated[float | None, quantity("angle", gt=0)] = None


class ScoreSection(Strict):
    weights: dict[str, float]

    @model_validator(mode="after")
    def _terms(self):
        for k, w in self.weights.items():
            if k not in SCORE_TERMS:
                raise ValueError(f"weights.{k}: unknown score term; allowed: {', '.join(SCORE_TERMS)}")
            if not (w >= 0.0 and w < float("inf")):
                raise ValueError(f"weights.{k}: {w!r}; allowed: a finite weight >= 0")
        if not any(w > 0 for w in self.weights.values()):
            raise ValueError("weights: every weight is 0; allowed: at least one weight > 0")
        return self


class SuiteEntry(Strict):
    name: str
    scenario: str
    levels: list[str] = Field(min_length=1)
    runs: int | None = Field(default=None, ge=1, le=1_000_000)
    duration: Annotated[float | None, quantity("time", gt=0, le=1e5)] = None
    metrics_start: Annotated[float | None, quantity("time", ge=0, le=1e5)] = None
    dispersion: list[DispersionSpec] = []
    #: criteria of this entry's runs that differ from the suite's (each key given replaces it)
    criteria: SuiteCriteria | None = None

    _name = field_validator("name")(check_name)
    _scenario = field_validator("scenario")(check_file_reference("scenario"))


class SuiteFile(Strict):
    suite: SuiteInfo
    levels: dict[str, dict]
    criteria: SuiteCriteria = SuiteCriteria()
    score: ScoreSection = ScoreSection(weights={"pass_rate": 1.0})
    entry: list[SuiteEntry] = Field(min_length=1)


class Suite:
    """A validated suite: its file, its levels resolved to ``[realism]`` tables, its entries
    each checked against its scenario at each of its levels."""

    def __init__(self, spec: SuiteFile, raw: dict, base_dir: Path | None, source: str, runs: int | None = None):
        self.spec = spec
        self.raw = raw
        self.base_dir = base_dir
        self.source = source
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= 1_000_000):
            raise InputError(f"--runs: {runs!r}; allowed: an integer 1..1000000")
        self.runs_override = runs
        for term, w in spec.score.weights.items():
            if term in TERMS and w > 0 and getattr(spec.criteria, TERMS[term][2]) is None:
                raise InputError.at(
                    source,
                    f"score.weights.{term}",
                    f"scores against criteria.{TERMS[term][2]}, "
                    "which the suite does not give; allowed: give the criterion, or weight 0",
                )
        self.levels = {name: self._level(name, []) for name in spec.levels}
        names = [e.name for e in spec.entry]
        for i, e in enumerate(spec.entry):
            if names.count(e.name) > 1:
                raise InputError.at(source, f"entry[{i}].name", f"{e.name!r} names two entries")
            for j, level in enumerate(e.levels):
                if level not in self.levels:
                    raise InputError.at(
                        source, f"entry[{i}].levels[{j}]", f"unknown level {level!r}; allowed: {', '.join(self.levels)}"
                    )
            if len(set(e.levels)) != len(e.levels):
                raise InputError.at(source, f"entry[{i}].levels", "a level is named twice")
        for j, name in enumerate(spec.suite.ablation_levels or []):
            if name not in spec.levels:
                raise InputError.at(
                    source, f"suite.ablation_levels[{j}]", f"unknown level {name!r}; allowed: {', '.join(spec.levels)}"
                )
        for j, name in enumerate(spec.suite.ablation_entries or []):
            if name not in names:
                raise InputError.at(
                    source, f"suite.ablation_entries[{j}]", f"unknown entry {name!r}; allowed: {', '.join(names)}"
                )

    def _level(self, name: str, seen: list[str]) -> dict:
        """The ``[realism]`` table of level ``name``, its ``include``s merged first."""
        if name in seen:
            raise InputError.at(
                self.source, f"levels.{name}.include", f"includes itself ({' -> '.join(seen + [name])})"
            )
        if name not in self.spec.levels:
            raise InputError.at(
                self.source,
                f"levels.{seen[-1]}.include",
                f"unknown level {name!r}; allowed: {', '.join(self.spec.levels)}",
            )
        table = dict(self.spec.levels[name])
        include = table.pop("include", [])
        if not isinstance(include, list) or not all(isinstance(v, str) for v in include):
            raise InputError.at(self.source, f"levels.{name}.include", "must be a list of level names")
        merged: dict = {}
        for other in include:
            merged.update(self._level(other, seen + [name]))
        merged.update(table)
        return merged

    @property
    def name(self) -> str:
        return self.spec.suite.name

    def entry_runs(self, entry: SuiteEntry, level: str | None = None) -> int:
        """The runs of ``entry`` (at ``level``): one where nothing is random (no dispersion,
        a level without components: every run would be the same), else ``--runs``, the
        entry's or the suite's."""
        if level is not None and not entry.dispersion and not self.levels[level]:
            return 1
        if self.runs_override is not None:
            return self.runs_override
        return entry.runs if entry.runs is not None else self.spec.suite.runs

    def criteria_of(self, entry_name: str) -> SuiteCriteria:
        """The criteria an entry's runs are judged by: the suite's, with the entry's own."""
        entry = next(e for e in self.spec.entry if e.name == entry_name)
        if entry.criteria is None:
            return self.spec.criteria
        return self.spec.criteria.model_copy(update=entry.criteria.model_dump(exclude_unset=True))

    def ablated(self, entry: SuiteEntry) -> bool:
        """Whether ``entry``'s realistic levels are flown again one component off at a time."""
        chosen = self.spec.suite.ablation_entries
        return len(entry.levels) > 1 and "ideal" in entry.levels and (chosen is None or entry.name in chosen)

    def ablated_level(self, level: str) -> bool:
        """Whether ``level`` is flown again one component off at a time (an ablated entry's)."""
        chosen = self.spec.suite.ablation_levels
        return chosen is None or level in chosen

    def cases(self) -> list[tuple[SuiteEntry, str]]:
        """Every (entry, level) the suite flies, in file order."""
        return [(e, level) for e in self.spec.entry for level in e.levels]

    def case_name(self, entry: SuiteEntry, level: str) -> str:
        return f"{entry.name}@{level}"

    def campaign_dict(
        self,
        entry: SuiteEntry,
        level: str,
        controllers: list[str],
        realism: dict | None = None,
        controller_params: dict | None = None,
    ) -> dict:
        """The campaign file (as a dict) of ``entry`` at ``level`` flown by ``controllers``;
        ``realism`` replaces the level's components (an ablation); ``controller_params``:
        label ``NAME@TAG`` (among ``controllers``) -> its parameter file."""
        s = self.spec.suite
        index = [e.name for e in self.spec.entry].index(entry.name)
        scenario = resolve_reference(
            entry.scenario,
            self.base_dir,
            ("scenarios", "verify/cases"),
            "scenario",
            self.source,
            f"entry[{index}].scenario",
        )
        q = lambda v, u: {"value": float(v), "unit": u}  # noqa: E731
        info = {
            "name": self.case_name(entry, level).replace("@", "-"),
            "scenario": str(scenario.resolve()),
            "controllers": list(controllers),
            "runs": self.entry_runs(entry, level),
            # each case its own random numbers, the same for every controller and ablation
            "seed": (s.seed + 7919 * index) % 2**63,
            "chunk_size": s.chunk_size,
            "controller_params": {k: str(Path(v).resolve()) for k, v in (controller_params or {}).items()},
        }
        if s.precision is not None:  # absent: each scenario's, and the campaign of a suite without the field
            info["precision"] = s.precision
        if entry.duration is not None:
            info["duration"] = q(entry.duration, "s")
        start = entry.metrics_start if entry.metrics_start is not None else s.metrics_start
        output = {"metrics_start": q(start, "s")}
        if s.history_interval is not None:
            output["history_interval"] = q(s.history_interval, "s")
        data = {
            "campaign": info,
            "output": output,
            "dispersion": [d.model_dump(exclude_none=True) for d in entry.dispersion],
        }
        table = self.levels[level] if realism is None else realism
        data["realism"] = {**table, "seed": (s.seed + 104729 * index) % 2**63} if table else {}
        return data

    def campaign(
        self,
        entry: SuiteEntry,
        level: str,
        controllers: list[str],
        realism: dict | None = None,
        controller_params: dict | None = None,
    ):
        """The checked ``Campaign`` of ``entry`` at ``level`` (errors name the suite's fields)."""
        data = self.campaign_dict(entry, level, controllers, realism, controller_params)
        index = [e.name for e in self.spec.entry].index(entry.name)
        source = f"{self.source}: entry[{index}] at level {level!r}"
        if data["campaign"].get("precision") == "float32":
            self._check_float32(data["campaign"]["scenario"], index, entry)
        try:
            campaign = campaign_from_dict(data, base_dir=None, source=source)
            sc = campaign.scenario  # the components' checks that need the sample period, here rather than mid-run
            sc.realism(1.0 / sc.spec.controller.sample_rate, sc.plant_params())
            return campaign
        except InputError as err:
            if not err.problems:
                raise
            from rlvsim.config import _format

            problems = [
                (f"levels.{level}" + f[len("realism") :] if f.startswith("realism") else f, t) for f, t in err.problems
            ]
            raise InputError(_format(source, problems), source=source, problems=problems) from None

    def _check_float32(self, scenario: str, index: int, entry: SuiteEntry) -> None:
        """Refuse the suite's ``precision = "float32"`` for entry ``index`` if its scenario is
        on a round Earth (``float32_refusal``: the reason), naming the suite's field."""
        from rlvsim.scenario import load_scenario
        from rlvsim.scenario.schema import float32_refusal

        problem = float32_refusal(load_scenario(scenario).spec.earth.model)
        if problem is not None:
            raise InputError.at(
                self.source,
                "suite.precision",
                f"entry[{index}] ({entry.name!r}, scenario {entry.scenario!r}): {problem}",
            )


def shipped_suites() -> list[str]:
    return shipped_names("suites")


def load_suite(name_or_path: str | Path, runs: int | None = None, precision: str | None = None) -> Suite:
    """Load and check a suite file (a path, or a shipped name such as ``reentry-v1``);
    ``runs`` replaces every entry's runs; ``precision`` replaces ``suite.precision``
    (validated as the file's would be)."""
    path = resolve_shipped(name_or_path, ("suites",), "suite")
    data = load_toml(path)
    if precision is not None and isinstance(data.get("suite"), dict):
        data = {**data, "suite": {**data["suite"], "precision": precision}}
    spec = validate(SuiteFile, data, str(path))
    return Suite(spec, data, base_dir=path.parent.resolve(), source=str(path), runs=runs)

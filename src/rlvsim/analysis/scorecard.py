"""The scorecard of an evaluation: which law to fly, and why.

``scorecard(suite, evaluation)`` reads the stores an ``evaluate`` wrote and reduces each
run to six numbers (the worst channel or surface of each):

* ``error_deg``: max |attitude error| over ``t >= metrics_start`` (after settling);
* ``rms_error_deg``: the RMS attitude error over the same window;
* ``command_deg``: max |commanded deflection| (before the actuators' limits);
* ``command_beyond_limit_s``: the time the command is beyond the surface's position limit;
* ``time_at_rate_limit_s``: the time a surface moves at its rate limit;
* ``total_variation_deg``: the total variation of the commanded deflection.

A run passes when it completed (status 0) and meets every criterion of the suite. A run
that failed is never dropped: its metrics count as infinitely bad in every percentile,
and it fails. Per controller and case (entry at level): the pass rate, the status
counts, the percentiles p50/p95/p99 of each metric, the worst run (failed first, the
earliest; else the largest error) with its draws and the command that replays it.

The overall score of a controller, in [0, 1], is the weighted mean of its terms, each a
mean over the cases (``SCORE_TERMS``): ``pass_rate``; ``error_p95`` = ``1 - min(1, p95 /
max_error)`` (and so on for ``command_p95``, ``time_at_rate_limit_p95`` against their
criteria, ``total_variation_p50`` against ``max_total_variation``); a term whose
criterion the suite does not give is refused when the suite loads.

The explanation: for every entry flown at ``ideal`` and another level, the change of
each controller's p95 error and pass rate between the two, and the share of each
component, measured as the change when that component alone is switched off
(``out/ablation``, same random numbers for the others).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rlvsim.sim.status import Status

if TYPE_CHECKING:
    import pandas as pd

PERCENTILES = (50, 95, 99)
#: per-run metric -> (store variable, reduction over channels/surfaces, unit, label)
RUN_METRICS = {
    "error_deg": ("max_abs_error_deg", "deg", "max |error| after settling"),
    "rms_error_deg": ("rms_error_deg", "deg", "RMS error after settling"),
    "command_deg": ("max_abs_deflection_command_deg", "deg", "max |commanded deflection|"),
    "command_beyond_limit_s": ("time_command_beyond_limit_s", "s", "time the command is beyond the position limit"),
    "time_at_rate_limit_s": ("time_at_rate_limit_s", "s", "time at the rate limit"),
    "total_variation_deg": ("total_variation_deg", "deg", "total variation of the command"),
}
from rlvsim.campaign.suite import TERMS  # noqa: E402  (score term -> (per-run metric, percentile, criterion))

CRITERIA = {
    "max_error": "error_deg",
    "max_command": "command_deg",
    "max_time_command_beyond_limit": "command_beyond_limit_s",
    "max_time_at_rate_limit": "time_at_rate_limit_s",
    "max_total_variation": "total_variation_deg",
}
R2D = 180.0 / math.pi


def _criterion_si_to_metric(name: str, value: float) -> float:
    return value * R2D if name in ("max_error", "max_command", "max_total_variation") else value


def runs_table(store_path: str, criteria) -> pd.DataFrame:
    """One row per (controller, run) of a store: status, t_fail, the per-run metrics (inf
    for a run that failed), pass, the draws."""
    import pandas as pd

    from rlvsim.campaign.store import CampaignStore

    with CampaignStore.open(store_path) as store:
        ds = store.dataset()
        setup_errors = store.setup_errors()
    rows = []
    draws = [str(d) for d in ds["draw"].values]
    for ci, ctrl in enumerate(ds["controller"].values):
        status = ds["status"].values[ci].astype(int)
        for r in range(status.shape[0]):
            ok = status[r] == 0
            row = {
                "controller": str(ctrl),
                "run": int(ds["run"].values[r]),
                "status": int(status[r]),
                "t_fail_s": float(ds["t_fail_s"].values[ci, r]),
                "setup_error": setup_errors.get(str(ctrl), ""),
            }
            for key, (var, _unit, _label) in RUN_METRICS.items():
                v = ds[var].values[ci, r]
                row[key] = float(np.nanmax(v)) if ok and np.any(np.isfinite(v)) else math.inf
            passed = bool(ok)
            for name, metric in CRITERIA.items():
                limit = getattr(criteria, name)
                if limit is not None:
                    passed &= row[metric] <= _criterion_si_to_metric(name, limit)
            row["passed"] = passed
            for d, v in zip(draws, ds["draw_value"].values[ci, r], strict=True):
                row[f"draw:{d}"] = float(v)
            rows.append(row)
    return pd.DataFrame(rows)


def _pct(values: np.ndarray, q: float) -> float:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan
    return float(np.percentile(v, q, method="higher")) if np.any(np.isinf(v)) else float(np.percentile(v, q))


@dataclass
class Scorecard:
    cards: pd.DataFrame  # controller x case
    ranking: pd.DataFrame
    weights: dict
    worst: pd.DataFrame
    explanation: pd.DataFrame
    sentences: list
    #: the score and rank of each controller over each level's cases alone
    by_level: pd.DataFrame = None
    #: per controller: its rank at ideal and at each other level, and the component whose
    #: switch-off moves its error most on the ablated entries
    rank_sentences: list[str] = field(default_factory=list)


def case_card(runs, case: str, entry: str, level: str, store: str) -> list[dict]:
    """Scorecard rows of one case, one per controller."""
    out = []
    for ctrl, g in runs.groupby("controller", sort=False):
        row = {
            "controller": ctrl,
            "case": case,
            "entry": entry,
            "level": level,
            "runs": len(g),
            "pass_rate": float(g["passed"].mean()),
            "completed": int((g["status"] == 0).sum()),
        }
        for code in sorted(set(g["status"])):
            if code != 0:
                row[f"status:{Status(code).name}"] = int((g["status"] == code).sum())
        for key in RUN_METRICS:
            for q in PERCENTILES:
                row[f"{key}_p{q}"] = _pct(g[key].values, q)
        failed = g[g["status"] != 0]
        worst = failed.sort_values("t_fail_s").iloc[0] if len(failed) else g.sort_values("error_deg").iloc[-1]
        row["worst_run"] = int(worst["run"])
        row["worst_status"] = Status(int(worst["status"])).name
        row["worst_error_deg"] = float(worst["error_deg"])
        row["worst_draws"] = "; ".join(f"{k[5:]}={worst[k]:.6g}" for k in g.columns if k.startswith("draw:"))
        row["replay"] = f"rlvsim campaign replay {store} {int(worst['run'])} --controller {ctrl}"
        row["setup_error"] = str(g["setup_error"].iloc[0]) if "setup_error" in g else ""  # why it was not flown
        out.append(row)
    return out


def _score_terms(cards, weights: dict, criteria) -> pd.DataFrame:
    import pandas as pd

    rows = []
    for ctrl, g in cards.groupby("controller", sort=False):
        row = {"controller": ctrl}
        total = 0.0
        for term, w in weights.items():
            if term == "pass_rate":
                value = float(g["pass_rate"].mean())
            else:
                metric, q, crit = TERMS[term]
                limit = _criterion_si_to_metric(crit, getattr(criteria, crit))
                value = float(np.mean([1.0 - min(1.0, v / limit) for v in g[f"{metric}_p{q}"].values]))
            row[term] = value
            total += w * value
        row["score"] = total / sum(weights.values())
        rows.append(row)
    df = pd.DataFrame(rows).sort_values("score", ascending=False, kind="stable").reset_index(drop=True)
    df.insert(0, "rank", np.arange(1, len(df) + 1))
    return df


def _by_level(cards, weights: dict, criteria) -> pd.DataFrame:
    """One row per controller: its score and rank over the cases of each level alone
    (``score@<level>``, ``rank@<level>``), levels in the order the suite first flies them."""
    import pandas as pd

    out = pd.DataFrame({"controller": list(dict.fromkeys(cards["controller"]))})
    for level in dict.fromkeys(cards["level"]):
        r = _score_terms(cards[cards.level == level], weights, criteria).set_index("controller")
        out[f"score@{level}"] = [float(r.loc[c, "score"]) if c in r.index else math.nan for c in out.controller]
        out[f"rank@{level}"] = [int(r.loc[c, "rank"]) if c in r.index else -1 for c in out.controller]
    return out


#: a score term -> the explanation's column of its metric's change per component (the
#: metric with the component on minus without it); the error's is named in every sentence
_TERM_CAUSE = {
    "pass_rate": "share_of_failures",
    "error_p95": "share_of_error_p95",
    "total_variation_p50": "share_of_total_variation_p50",
}


def _cause(ex, column: str):
    """``(component, summed change, entries)``: the component whose switch-off moves
    ``column`` most, summed over the ablated entries; None where no change is finite."""
    if column not in ex.columns:
        return None
    finite = ex[np.isfinite(ex[column])]
    if not len(finite):
        return None
    share = finite.groupby("component", sort=False)[column].sum()
    top = share.abs().idxmax()
    mine = finite[(finite.component == top) & (finite[column] != 0.0)]  # the entries where it acts
    return top, float(share[top]), ", ".join(dict.fromkeys(mine["entry"]))


def _rank_changes(by_level, explanation, terms=None, weights=None) -> list[str]:
    """Per controller, its rank at ``ideal`` and at each other level, and the mechanism,
    from the numbers of the runs: over the ablated entries, the component whose switch-off
    changes its p95 error most (summed over those entries), with that change. With
    ``terms`` (level -> ``_score_terms`` of that level's cases) and ``weights``: its score's
    terms at both levels, the one whose weighted change moves the score most, and, where
    the ablations measure that term's metric, the component that moves it most."""
    levels = [c[len("rank@") :] for c in by_level.columns if c.startswith("rank@")]
    if "ideal" not in levels:
        return []
    out = []
    n = len(by_level)
    for _, r in by_level.iterrows():
        for level in levels:
            if level == "ideal" or r[f"rank@{level}"] < 0 or r["rank@ideal"] < 0:
                continue
            a, b = int(r["rank@ideal"]), int(r[f"rank@{level}"])
            move = "keeps" if a == b else "rises from" if b < a else "falls from"
            text = (
                f"{r.controller} {move} rank {a} of {n} at ideal"
                + ("" if a == b else f" to rank {b}")
                + f" at {level} (score {r['score@ideal']:.3f} -> {r[f'score@{level}']:.3f})."
            )
            ex = (
                explanation[(explanation.controller == r.controller) & (explanation.level == level)]
                if len(explanation)
                else explanation
            )
            top_term = None
            if terms is not None and weights and level in terms and "ideal" in terms:
                t0 = terms["ideal"].set_index("controller")
                t1 = terms[level].set_index("controller")
                if r.controller in t0.index and r.controller in t1.index:
                    total = sum(weights.values())
                    moves = {
                        k: w * (t1.loc[r.controller, k] - t0.loc[r.controller, k]) / total for k, w in weights.items()
                    }
                    top_term = max(moves, key=lambda k: abs(moves[k]))
                    listed = ", ".join(
                        f"{k} {t0.loc[r.controller, k]:.3f} -> {t1.loc[r.controller, k]:.3f}" for k in weights
                    )
                    text += (
                        f" Its score's terms, ideal -> {level}: {listed}; the one that moves its score most "
                        f"is {top_term} ({moves[top_term]:+.3f})."
                    )
            if len(ex):
                err = _cause(ex, "share_of_error_p95")
                if err is not None:
                    text += (
                        f" On the ablated entries ({err[2]}) the component that moves its p95 error most is "
                        f"{err[0]}: it adds {err[1]:+.3g} deg summed over them (the error with it minus without)."
                    )
                else:
                    text += " On the ablated entries every ablation still fails runs: no single component explains it."
                if top_term in _TERM_CAUSE and top_term != "error_p95":
                    c = _cause(ex, _TERM_CAUSE[top_term])
                    if c is not None and c[1] != 0.0 and top_term == "pass_rate":
                        text += (
                            f" The component whose switch-off changes its pass rate most there is {c[0]}: "
                            f"{-c[1]:+.0%} summed over {c[2]}."
                        )
                    elif c is not None and c[1] != 0.0:
                        text += (
                            f" The component that moves its command's total variation (p50) most there is {c[0]}: "
                            f"it adds {c[1]:+.3g} deg summed over {c[2]} (with it minus without)."
                        )
            out.append(text)
    return out


def _explain(cards, ablation_cards, suite) -> tuple[pd.DataFrame, list[str]]:
    """Per controller and entry flown at ``ideal`` and another level: the change of p95
    error and pass rate, and each component's share (its ablation)."""
    import pandas as pd

    rows, sentences = [], []
    for entry in suite.spec.entry:
        if "ideal" not in entry.levels:
            continue
        for level in entry.levels:
            if level == "ideal":
                continue
            for ctrl in cards["controller"].unique():
                base = cards[(cards.entry == entry.name) & (cards.level == "ideal") & (cards.controller == ctrl)]
                real = cards[(cards.entry == entry.name) & (cards.level == level) & (cards.controller == ctrl)]
                if base.empty or real.empty:
                    continue
                e0, e1 = float(base["error_deg_p95"].iloc[0]), float(real["error_deg_p95"].iloc[0])
                p0, p1 = float(base["pass_rate"].iloc[0]), float(real["pass_rate"].iloc[0])
                shares = []
                ab: Any = (
                    ablation_cards[
                        (ablation_cards.entry == entry.name)
                        & (ablation_cards.level == level)
                        & (ablation_cards.controller == ctrl)
                    ]
                    if len(ablation_cards)
                    else []
                )
                v0, v1 = (float(x["total_variation_deg_p50"].iloc[0]) for x in (base, real))
                for _, a in ab.iterrows() if len(ab) else []:
                    without = float(a["error_deg_p95"])
                    tv_without = float(a["total_variation_deg_p50"])
                    shares.append((a["without"], e1 - without, p1 - float(a["pass_rate"])))
                    rows.append(
                        {
                            "controller": ctrl,
                            "entry": entry.name,
                            "level": level,
                            "component": a["without"],
                            "error_p95_ideal": e0,
                            "error_p95_level": e1,
                            "error_p95_without": without,
                            "share_of_error_p95": e1 - without,
                            "pass_rate_ideal": p0,
                            "pass_rate_level": p1,
                            "pass_rate_without": float(a["pass_rate"]),
                            # the pass rate the component costs (with it minus without, so < 0 where it fails runs)
                            "share_of_failures": p1 - float(a["pass_rate"]),
                            "total_variation_p50_ideal": v0,
                            "total_variation_p50_level": v1,
                            "total_variation_p50_without": tv_without,
                            "share_of_total_variation_p50": v1 - tv_without,
                        }
                    )
                finite = [s for s in shares if math.isfinite(s[1])]
                top = max(finite, key=lambda s: abs(s[1])) if finite else None
                text = (
                    f"{ctrl} on {entry.name}: p95 error {e0:.3g} deg at ideal, {e1:.3g} deg at {level}; "
                    f"pass rate {p0:.0%} -> {p1:.0%}."
                )
                if top is not None:
                    text += (
                        f" The largest single cause is {top[0]}: switching it off alone changes the p95 error "
                        f"by {-top[1]:+.3g} deg."
                    )
                elif shares:
                    text += " Every ablation still fails some runs (infinite p95): no single component explains it."
                sentences.append(text)
    return pd.DataFrame(rows), sentences


def scorecard(suite, evaluation) -> Scorecard:
    """The scorecard, ranking, worst runs and explanation of ``evaluation`` (an
    ``rlvsim.campaign.evaluate.Evaluation``) on ``suite``."""
    import pandas as pd

    crit = suite.spec.criteria
    main_rows, ab_rows = [], []
    for case in evaluation.cases:
        runs = runs_table(case.store, suite.criteria_of(case.entry))
        rows = case_card(runs, f"{case.entry}@{case.level}", case.entry, case.level, case.store)
        if case.without is None:
            main_rows += rows
        else:
            ab_rows += [{**r, "without": case.without} for r in rows]
    cards = pd.DataFrame(main_rows)
    ablation = pd.DataFrame(ab_rows)
    weights = dict(suite.spec.score.weights)
    ranking = _score_terms(cards, weights, crit)
    worst = cards[["controller", "case", "worst_run", "worst_status", "worst_error_deg", "worst_draws", "replay"]]
    explanation, sentences = _explain(cards, ablation, suite)
    by_level = _by_level(cards, weights, crit)
    terms = {level: _score_terms(cards[cards.level == level], weights, crit) for level in dict.fromkeys(cards.level)}
    return Scorecard(
        cards=cards,
        ranking=ranking,
        weights=weights,
        worst=worst,
        explanation=explanation,
        sentences=sentences,
        by_level=by_level,
        rank_sentences=_rank_changes(by_level, explanation, terms, weights),
    )


# ----------------------------------------------------------------------------- writing

_CARD_COLUMNS = [
    "controller",
    "case",
    "runs",
    "pass_rate",
    "completed",
    "error_deg_p50",
    "error_deg_p95",
    "error_deg_p99",
    "rms_error_deg_p50",
    "rms_error_deg_p95",
    "command_deg_p95",
    "time_at_rate_limit_s_p95",
    "total_variation_deg_p50",
    "worst_run",
    "worst_status",
]


def _md_table(df, columns) -> str:
    from rlvsim.analysis.metrics import format_value

    cols = [c for c in columns if c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            cells.append(
                f"{v:.0%}"
                if c == "pass_rate" and isinstance(v, float)
                else format_value(v)
                if isinstance(v, float)
                else str(v)
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pass_rate_figure(cards, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(cards["case"]))
    ctrls = list(dict.fromkeys(cards["controller"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.5 * len(cases) * max(1, len(ctrls)) / 2), 4.0))
    width = 0.8 / max(1, len(ctrls))
    for k, ctrl in enumerate(ctrls):
        vals = [
            float(cards[(cards.case == c) & (cards.controller == ctrl)]["pass_rate"].iloc[0])
            if len(cards[(cards.case == c) & (cards.controller == ctrl)])
            else np.nan
            for c in cases
        ]
        ax.bar(np.arange(len(cases)) + k * width, vals, width, label=ctrl)
    ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, cases, rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("pass rate")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, ncol=4)
    ax.set_title("pass rate per suite entry")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _percentile_figure(cards, path):
    """p50 / p95 / p99 of the max error after settling, per case and controller (a line of
    three points per controller: the percentile envelope over the runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(cards["case"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(cases)), 4.0))
    for ctrl, g in cards.groupby("controller", sort=False):
        g = g.set_index("case").reindex(cases)
        x = np.arange(len(cases))
        p50, p95, p99 = (
            np.where(np.isfinite(g[f"error_deg_p{q}"]), g[f"error_deg_p{q}"], np.nan) for q in (50, 95, 99)
        )
        (line,) = ax.plot(x, p50, marker="o", ms=3, label=ctrl)
        ax.fill_between(x, p50, p99, color=line.get_color(), alpha=0.15)
        ax.plot(x, p95, ls="--", color=line.get_color(), lw=0.8)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(cases)), cases, rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("max |error| after settling (deg)")
    ax.set_title("percentile envelope over the runs: p50 (line), p95 (dashed), to p99 (band); failed runs off scale")
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _envelope_figure(entry: str, cases: list, path) -> bool:
    """The percentile envelope over the runs of max |error| (over the channels) against
    time, per controller, one panel per level of ``entry``: p50 (line) to p95 (band). Needs
    stores with histories; False when none has them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rlvsim.campaign.store import CampaignStore

    panels = []
    for case in cases:
        with CampaignStore.open(case.store) as store:
            ds = store.dataset()
        if "error_deg" not in ds:
            continue
        panels.append((case.level, ds))
    if not panels:
        return False
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False, sharey=True)
    for ax, (level, ds) in zip(axes[0], panels, strict=True):
        t = ds["history_time"].values
        for ci, ctrl in enumerate(ds["controller"].values):
            e = np.nanmax(np.abs(ds["error_deg"].values[ci]), axis=-1)  # (run, time)
            with np.errstate(all="ignore"):
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    p50, p95 = np.nanpercentile(e, 50, axis=0), np.nanpercentile(e, 95, axis=0)
            (line,) = ax.plot(t, p50, lw=1.0, label=str(ctrl))
            ax.fill_between(t, p50, p95, color=line.get_color(), alpha=0.15)
        ax.set_yscale("log")
        ax.set_title(f"{entry} at {level}", fontsize=9)
        ax.set_xlabel("time (s)")
    axes[0][0].set_ylabel("max |error| (deg): p50 to p95")
    axes[0][-1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_scorecard(card: Scorecard, out, suite_name: str, evaluation=None) -> dict:
    """Write ``scorecard.csv``/``.md``, ``ranking.csv``/``.md``, ``worst_runs.csv``,
    ``explanation.csv`` and ``report.html`` (leaderboard, figures, worst runs with their
    replay commands, the explanation) to ``out``. Returns the paths."""
    import html
    from pathlib import Path

    from rlvsim.analysis.report import _STYLE, _figure_html

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, df in (
        ("scorecard", card.cards),
        ("ranking", card.ranking),
        ("worst_runs", card.worst),
        ("explanation", card.explanation),
        ("ranking_by_level", card.by_level),
    ):
        paths[name] = out / f"{name}.csv"
        df.to_csv(paths[name], index=False)
    weights = ", ".join(f"{k} {v:g}" for k, v in card.weights.items())
    # the runs' arithmetic (docs/precision.md), where the evaluation is known
    arithmetic = f"Flown in {evaluation.precision} (docs/precision.md)." if evaluation is not None else ""
    md = [
        f"# Scorecard: {suite_name}",
        "",
        f"Score weights: {weights}." + (f" {arithmetic}" if arithmetic else ""),
        "",
        "## Ranking",
        "",
        _md_table(card.ranking, list(card.ranking.columns)),
        "",
        "## Ranking per level",
        "",
        _md_table(card.by_level, list(card.by_level.columns)),
        "",
        "## Per entry",
        "",
        _md_table(card.cards, _CARD_COLUMNS),
        "",
        "## Why the ranking changes",
        "",
    ]
    md += [f"- {s}" for s in card.rank_sentences]
    md += [f"- {s}" for s in card.sentences] or ["(no entry is flown at `ideal` and another level)"]
    not_flown = card.cards[card.cards["setup_error"].astype(bool)] if "setup_error" in card.cards else card.cards[:0]
    if len(not_flown):  # counted above as failures (SETUP_FAILED); here is why
        md += ["", "## Not flown: the controller could not be set up", ""]
        md += [f"- {r.controller} on {r.case}: {r.setup_error}" for r in not_flown.itertuples()]
    (out / "scorecard.md").write_text("\n".join(md) + "\n")
    (out / "ranking.md").write_text(
        f"# Ranking: {suite_name}\n\nScore weights: {weights}.\n\n"
        + _md_table(card.ranking, list(card.ranking.columns))
        + "\n\n## Per level\n\n"
        + _md_table(card.by_level, list(card.by_level.columns))
        + "\n\n"
        + "".join(f"- {s}\n" for s in card.rank_sentences)
    )
    paths["scorecard_md"] = out / "scorecard.md"
    figs = [out / "pass_rate.png", out / "error_percentiles.png"]
    _pass_rate_figure(card.cards, figs[0])
    _percentile_figure(card.cards, figs[1])
    if evaluation is not None:
        main = [c for c in evaluation.cases if c.without is None]
        for entry in dict.fromkeys(c.entry for c in main):
            path = out / f"envelope_{entry}.png"
            if _envelope_figure(entry, [c for c in main if c.entry == entry], path):
                figs.append(path)

    def table(df, cols):
        cols = [c for c in cols if c in df.columns]
        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        body = "".join(
            "<tr>"
            + "".join(f"<td>{html.escape(f'{r[c]:.4g}' if isinstance(r[c], float) else str(r[c]))}</td>" for c in cols)
            + "</tr>"
            for _, r in df.iterrows()
        )
        return f'<table class="claims"><tr>{head}</tr>{body}</table>'

    page = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(suite_name)} scorecard</title>"
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>Scorecard: {html.escape(suite_name)}</h1>",
        f"<p>Score weights: {html.escape(weights)}.</p>",
    ]
    if evaluation is not None:
        page.append(f"<p>{evaluation.runs} runs in {evaluation.wall_s:.0f} s. {html.escape(arithmetic)}</p>")
    page += [
        "<h2>Leaderboard</h2>",
        table(card.ranking, list(card.ranking.columns)),
        "<h3>Per level</h3>",
        table(card.by_level, list(card.by_level.columns)),
        *(_figure_html(f) for f in figs),
        "<h2>Per entry</h2>",
        table(card.cards, _CARD_COLUMNS),
        "<h2>Worst runs</h2>",
        table(card.worst, list(card.worst.columns)),
        "<h2>Why the ranking changes</h2>",
        "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in card.rank_sentences + card.sentences) + "</ul>",
        table(card.explanation, list(card.explanation.columns)) if len(card.explanation) else "",
        "</body></html>",
    ]
    paths["report"] = out / "report.html"
    paths["report"].write_text("\n".join(page))
    return paths

"""Suites and ``rlvsim evaluate``: suite files checked field by field, every case a campaign,
failed runs counted, the scorecard and ranking computed from the stores, the ablation that
explains a change, a controller given by file path scored like a shipped one."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rlvsim.campaign.suite import load_suite
from rlvsim.config import InputError

ROOT = Path(__file__).resolve().parents[1]
PD = f"{ROOT / 'examples' / 'controllers' / 'pd.py'}:PD"

SUITE = """
[suite]
name = "tiny"
seed = 11
runs = 2
metrics_start = { value = 0.1, unit = "s" }
chunk_size = 2
history_interval = { value = 0.1, unit = "s" }

[levels.ideal]

[levels.flight]
computation = { delay = { value = 0.004, unit = "s" } }

[criteria]
max_error = { value = 5.0, unit = "deg" }
max_command = { value = 30.0, unit = "deg" }

[score.weights]
pass_rate = 0.5
error_p95 = 0.5

[[entry]]
name = "c2"
scenario = "case2"
levels = ["ideal", "flight"]
duration = { value = 0.3, unit = "s" }

[[entry.dispersion]]
target = "initial.roll"
mode = "offset"
distribution = "uniform"
low = -1.0
high = 1.0
unit = "deg"
"""


def _write(tmp_path, text=SUITE, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_suite_file_is_checked_field_by_field(tmp_path):
    s = load_suite(_write(tmp_path))
    assert [(e.name, lv) for e, lv in s.cases()] == [("c2", "ideal"), ("c2", "flight")]
    assert s.levels["ideal"] == {} and "computation" in s.levels["flight"]
    assert [s.entry_runs(s.spec.entry[0], lv) for lv in ("ideal", "flight")] == [2, 2]  # dispersed: random at both
    plain = load_suite(_write(tmp_path, SUITE[: SUITE.index("[[entry.dispersion]]")], "plain.toml"))
    # nothing random at ideal without dispersions: one run stands for all; the flight's instruments are random
    assert [plain.entry_runs(plain.spec.entry[0], lv) for lv in ("ideal", "flight")] == [1, 2]
    bad = SUITE.replace('levels = ["ideal", "flight"]', 'levels = ["ideal", "fligth"]')
    with pytest.raises(InputError, match=r"entry\[0\]\.levels\[1\]: unknown level 'fligth'; allowed: ideal, flight"):
        load_suite(_write(tmp_path, bad, "bad1.toml"))
    bad = SUITE.replace("error_p95 = 0.5", "error_p95 = 0.5\ntime_at_rate_limit_p95 = 1.0")
    with pytest.raises(
        InputError,
        match=r"score\.weights\.time_at_rate_limit_p95: scores against "
        r"criteria\.max_time_at_rate_limit",
    ):
        load_suite(_write(tmp_path, bad, "bad2.toml"))
    bad = SUITE.replace('delay = { value = 0.004, unit = "s" }', 'delay = { value = 4, unit = "deg" }')
    s = load_suite(_write(tmp_path, bad, "bad3.toml"))  # a level is checked against the scenario it is flown with
    with pytest.raises(InputError, match=r"levels\.flight\.computation\.delay"):
        s.campaign(s.spec.entry[0], "flight", ["pid"])
    bad = SUITE.replace("[levels.flight]", '[levels.flight]\ninclude = ["flight"]')
    with pytest.raises(InputError, match=r"levels\.flight\.include: includes itself"):
        load_suite(_write(tmp_path, bad, "bad4.toml"))


def test_a_failed_run_is_never_dropped_and_counts_as_infinitely_bad():
    from rlvsim.analysis.scorecard import case_card

    runs = pd.DataFrame(
        [
            {
                "controller": "x",
                "run": 0,
                "status": 0,
                "t_fail_s": math.nan,
                "error_deg": 0.5,
                "rms_error_deg": 0.1,
                "command_deg": 3.0,
                "command_beyond_limit_s": 0.0,
                "time_at_rate_limit_s": 0.0,
                "total_variation_deg": 1.0,
                "passed": True,
            },
            {
                "controller": "x",
                "run": 1,
                "status": 4,
                "t_fail_s": 4.0,
                "error_deg": math.inf,
                "rms_error_deg": math.inf,
                "command_deg": math.inf,
                "command_beyond_limit_s": math.inf,
                "time_at_rate_limit_s": math.inf,
                "total_variation_deg": math.inf,
                "passed": False,
            },
        ]
    )
    row = case_card(runs, "e@l", "e", "l", "S.zarr")[0]
    assert row["runs"] == 2 and row["pass_rate"] == 0.5 and row["completed"] == 1
    assert row["status:DIVERGED"] == 1
    assert row["error_deg_p50"] == math.inf and row["error_deg_p99"] == math.inf  # "higher": a failure is not averaged
    assert row["worst_run"] == 1 and row["worst_status"] == "DIVERGED"
    assert row["replay"] == "rlvsim campaign replay S.zarr 1 --controller x"


def test_the_ranking_per_level_and_its_change_come_from_the_cards_and_the_ablations():
    from types import SimpleNamespace

    from rlvsim.analysis.scorecard import _by_level, _rank_changes

    cards = pd.DataFrame(
        [  # a is better at ideal, b at flight
            {"controller": "a", "entry": "e", "level": "ideal", "pass_rate": 1.0, "error_deg_p95": 0.1},
            {"controller": "b", "entry": "e", "level": "ideal", "pass_rate": 1.0, "error_deg_p95": 0.5},
            {"controller": "a", "entry": "e", "level": "flight", "pass_rate": 0.5, "error_deg_p95": 1.5},
            {"controller": "b", "entry": "e", "level": "flight", "pass_rate": 1.0, "error_deg_p95": 0.6},
        ]
    )
    criteria = SimpleNamespace(max_error=np.radians(2.0))
    by = _by_level(cards, {"pass_rate": 0.5, "error_p95": 0.5}, criteria).set_index("controller")
    assert by.loc["a", "rank@ideal"] == 1 and by.loc["a", "rank@flight"] == 2
    assert by.loc["a", "score@flight"] == pytest.approx(0.5 * 0.5 + 0.5 * (1 - 1.5 / 2.0))
    explanation = pd.DataFrame(
        [
            {"controller": "a", "entry": "e", "level": "flight", "component": "gyro", "share_of_error_p95": 0.2},
            {"controller": "a", "entry": "e", "level": "flight", "component": "actuator", "share_of_error_p95": 1.1},
            {"controller": "b", "entry": "e", "level": "flight", "component": "gyro", "share_of_error_p95": 0.05},
        ]
    )
    text = _rank_changes(by.reset_index(), explanation)
    assert text[0].startswith("a falls from rank 1 of 2 at ideal to rank 2 at flight")
    assert "is actuator: it adds +1.1 deg" in text[0]
    assert text[1].startswith("b rises from rank 2 of 2 at ideal to rank 1 at flight") and "gyro" in text[1]


def test_the_rank_change_names_the_score_term_that_moves_most_and_its_cause():
    """The term whose weighted change moves the score most is named with both values, and,
    where the ablations measure its metric (here the total variation), the component that
    moves it most; with a weight of 0 on the total variation, the pass rate is named."""
    from types import SimpleNamespace

    from rlvsim.analysis.scorecard import _by_level, _rank_changes, _score_terms

    criteria = SimpleNamespace(max_error=np.radians(2.0), max_total_variation=np.radians(100.0))
    cards = pd.DataFrame(
        [  # the total variation of a's command grows from 10 to 90 deg at flight, its pass rate to 0.9
            {
                "controller": c,
                "entry": "e",
                "level": lv,
                "pass_rate": p,
                "error_deg_p95": 0.5,
                "total_variation_deg_p50": tv,
            }
            for c, lv, p, tv in (
                ("a", "ideal", 1.0, 10.0),
                ("a", "flight", 0.9, 90.0),
                ("b", "ideal", 1.0, 20.0),
                ("b", "flight", 1.0, 30.0),
            )
        ]
    )
    explanation = pd.DataFrame(
        [
            {
                "controller": "a",
                "entry": "e",
                "level": "flight",
                "component": comp,
                "share_of_error_p95": 0.01,
                "share_of_failures": fail,
                "share_of_total_variation_p50": tv,
            }
            for comp, fail, tv in (("gyro", 0.0, 55.0), ("turbulence", -0.1, 5.0))
        ]
    )

    def sentences(weights):
        terms = {lv: _score_terms(cards[cards.level == lv], weights, criteria) for lv in ("ideal", "flight")}
        by = _by_level(cards, weights, criteria)
        return {s.split()[0]: s for s in _rank_changes(by, explanation, terms, weights)}

    a = sentences({"pass_rate": 0.5, "error_p95": 0.2, "total_variation_p50": 0.3})["a"]
    assert "total_variation_p50 0.900 -> 0.100" in a and "pass_rate 1.000 -> 0.900" in a
    assert "moves its score most is total_variation_p50 (-0.240)" in a  # 0.3 * (0.1 - 0.9)
    assert "total variation (p50) most there is gyro: it adds +55 deg summed over e" in a
    a = sentences({"pass_rate": 0.5, "error_p95": 0.5, "total_variation_p50": 0.0})["a"]
    assert "moves its score most is pass_rate (-0.050)" in a
    assert "changes its pass rate most there is turbulence: +10% summed over e" in a


FUSSY = """
import dataclasses
from typing import ClassVar

from rlvsim.control.base import ControllerBase


@dataclasses.dataclass(frozen=True)
class Fussy(ControllerBase):
    name: ClassVar[str] = "fussy"

    @classmethod
    def build(cls, parameters, ctx):
        raise ValueError("this vehicle has no body flap")

    def init(self, params, meas):
        return None

    def step(self, params, state, t, meas, ref):
        raise NotImplementedError
"""


def test_a_controller_that_cannot_be_set_up_fails_its_runs_and_the_others_fly(tmp_path):
    from rlvsim.analysis.scorecard import case_card, runs_table
    from rlvsim.campaign.execute import run_campaign
    from rlvsim.campaign.store import CampaignStore
    from rlvsim.sim.status import Status

    (tmp_path / "fussy.py").write_text(FUSSY)
    fussy = f"{tmp_path / 'fussy.py'}:Fussy"
    suite = load_suite(_write(tmp_path))
    entry = suite.spec.entry[0]
    campaign = suite.campaign(entry, "ideal", ["pid", fussy])
    with pytest.raises(InputError, match="body flap"):  # a campaign reports it ...
        run_campaign(campaign, tmp_path / "raise.zarr", workers=0, progress=False)
    run_campaign(
        campaign, tmp_path / "s.zarr", workers=0, progress=False, keep_setup_errors=True
    )  # ... evaluate flies on
    with CampaignStore.open(tmp_path / "s.zarr") as store:
        ds = store.dataset()
        errors = store.setup_errors()
    status = ds["status"].values
    assert list(status[0]) == [0, 0] and list(status[1]) == [int(Status.SETUP_FAILED)] * 2
    assert np.all(np.isnan(ds["max_abs_error_deg"].values[1])) and np.all(
        np.isfinite(ds["max_abs_error_deg"].values[0])
    )
    assert "fussy.py" in errors[fussy] and "body flap" in errors[fussy]  # at the user's file
    rows = {
        r["controller"]: r
        for r in case_card(
            runs_table(str(tmp_path / "s.zarr"), suite.spec.criteria), "c2@ideal", "c2", "ideal", "s.zarr"
        )
    }
    assert rows[fussy]["pass_rate"] == 0.0 and rows[fussy]["status:SETUP_FAILED"] == 2  # counted, not dropped
    assert "body flap" in rows[fussy]["setup_error"] and rows["pid"]["setup_error"] == ""


@pytest.mark.slow
def test_evaluate_writes_a_scorecard_computed_from_its_stores(tmp_path):
    from rlvsim.analysis.scorecard import RUN_METRICS, runs_table, scorecard, write_scorecard
    from rlvsim.campaign.evaluate import evaluate
    from rlvsim.campaign.replay import replay_run

    suite = load_suite(_write(tmp_path))
    soft = tmp_path / "soft.toml"  # other gains for pid, flown beside its shipped ones
    soft.write_text('natural_frequency = { value = [2.0, 2.0, 2.0], unit = "rad/s" }\n')
    ev = evaluate(suite, ["pid", PD], tmp_path / "out", progress=False, controller_params={"pid": soft})
    assert [(c.entry, c.level, c.without) for c in ev.cases] == [
        ("c2", "ideal", None),
        ("c2", "flight", None),
        ("c2", "flight", "computation"),
    ]
    card = scorecard(suite, ev)
    assert set(card.cards["controller"]) == {"pid", PD, "pid@soft"}  # the file's controller scored like a shipped one
    ideal_rows = card.cards[card.cards.case == "c2@ideal"].set_index("controller")
    assert ideal_rows.loc["pid@soft", "error_deg_p50"] != ideal_rows.loc["pid", "error_deg_p50"]  # its own gains
    # every number of the card is the stores' own: recompute one from the store
    flight = next(c for c in ev.cases if c.level == "flight" and c.without is None)
    runs = runs_table(flight.store, suite.spec.criteria)
    pid = runs[runs.controller == "pid"]
    row = card.cards[(card.cards.controller == "pid") & (card.cards.case == "c2@flight")].iloc[0]
    assert row["error_deg_p95"] == pytest.approx(np.percentile(pid["error_deg"], 95))
    assert row["pass_rate"] == pytest.approx(pid["passed"].mean())
    # the score is the weighted mean of its terms, each from the cards
    r = card.ranking[card.ranking.controller == "pid"].iloc[0]
    cards = card.cards[card.cards.controller == "pid"]
    limit = np.degrees(suite.spec.criteria.max_error)
    error_term = np.mean([1 - min(1, v / limit) for v in cards["error_deg_p95"]])
    assert r["score"] == pytest.approx(0.5 * cards["pass_rate"].mean() + 0.5 * error_term)
    # the ablation without the only component is the ideal flight with the flight's seed: same dynamics
    ideal = card.cards[(card.cards.case == "c2@ideal") & (card.cards.controller == "pid")].iloc[0]
    ab = card.explanation[(card.explanation.controller == "pid")].iloc[0]
    assert ab["component"] == "computation"
    assert ab["error_p95_without"] == pytest.approx(ideal["error_deg_p95"], rel=1e-9)
    assert any("pid on c2" in s and "computation" in s for s in card.sentences)
    paths = write_scorecard(card, tmp_path / "out", suite.name, ev)
    for key in ("scorecard", "ranking", "worst_runs", "explanation", "scorecard_md", "report"):
        assert paths[key].stat().st_size > 0
    assert "Leaderboard" in paths["report"].read_text()
    assert (tmp_path / "out" / "envelope_c2.png").stat().st_size > 0  # the envelope over time, from the histories
    # the worst run replays to the stored numbers
    worst = card.cards[(card.cards.controller == "pid") & (card.cards.case == "c2@flight")].iloc[0]
    rep = replay_run(flight.store, int(worst["worst_run"]), "pid")
    assert not rep.mismatches
    assert not replay_run(flight.store, 0, "pid@soft").mismatches  # a replay flies the label's own parameters
    assert set(RUN_METRICS) <= set(runs.columns)


def test_a_field_added_to_the_schema_leaves_old_fingerprints_alone(tmp_path):
    """``realism.off`` at its default is not part of a campaign's fingerprint (a store made
    before the field existed resumes); switched on, it makes another campaign."""
    suite = load_suite(_write(tmp_path))
    entry = suite.spec.entry[0]
    plain = suite.campaign(entry, "flight", ["pid"])
    assert "off" not in plain.fingerprint()["scenario"]["realism"]
    table = suite.levels["flight"]
    off = suite.campaign(entry, "flight", ["pid"], realism={**table, "off": ["computation"]})
    assert off.fingerprint()["scenario"]["realism"]["off"] == ["computation"]
    assert off.fingerprint_hash() != plain.fingerprint_hash()


def test_a_store_made_before_the_precision_fields_existed_still_resumes():
    """``campaign.precision`` and ``simulation.precision`` at their defaults leave the
    fingerprint as it was before they existed: the hash below is the shipped campaign's at
    commit 90df4c6 (8 runs), before the float32 mode. A float32 campaign is another one."""
    from rlvsim.campaign.spec import load_campaign

    assert load_campaign("case2_dispersed", runs=8).fingerprint_hash() == (
        "547852a13d8dc44c639483689bddb786c403da66928dd8484a42948318bc0d0a"
    )
    f32 = load_campaign("case2_dispersed", runs=8, precision="float32")
    assert f32.fingerprint()["file"]["campaign"]["precision"] == "float32"
    assert f32.fingerprint_hash() != load_campaign("case2_dispersed", runs=8).fingerprint_hash()

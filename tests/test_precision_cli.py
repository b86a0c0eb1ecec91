"""The float32 mode of a suite (``[suite] precision``), of ``rlvsim evaluate --precision``
and of ``rlvsim compare --precision``: the option reaches the runs (their numbers move off
float64's by the rounding), the results say the arithmetic, an unknown precision names
its field, and a round Earth is refused naming the suite's entry.

The flights are case 2 with PID, 0.2 s long."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from rlvsim.campaign.suite import load_suite  # noqa: E402
from rlvsim.cli import app  # noqa: E402
from rlvsim.config import InputError  # noqa: E402

runner = CliRunner()

SUITE = """
[suite]
name = "tiny32"
seed = 11
runs = 1
metrics_start = { value = 0.1, unit = "s" }
chunk_size = 1
PRECISION

[levels.ideal]

[criteria]
max_error = { value = 5.0, unit = "deg" }

[score.weights]
pass_rate = 0.5
error_p95 = 0.5

[[entry]]
name = "c2"
scenario = "SCENARIO"
levels = ["ideal"]
duration = { value = 0.2, unit = "s" }
"""


def _suite(tmp_path, precision: str | None = None, scenario: str = "case2", name: str = "tiny32.toml") -> Path:
    line = "" if precision is None else f'precision = "{precision}"'
    path = tmp_path / name
    path.write_text(SUITE.replace("PRECISION", line).replace("SCENARIO", scenario))
    return path


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def test_a_suite_sets_the_precision_of_every_case_and_refuses_an_unknown_one(tmp_path):
    """``[suite] precision`` (or ``load_suite(precision=)``, as ``--precision`` gives it)
    reaches every case's campaign and what its workers receive; absent, the scenario's."""
    entry = lambda s: s.spec.entry[0]  # noqa: E731
    for suite in (load_suite(_suite(tmp_path, "float32")), load_suite(_suite(tmp_path), precision="float32")):
        camp = suite.campaign(entry(suite), "ideal", ["pid"])
        assert camp.scenario.spec.simulation.precision == "float32"
        assert camp.raw["campaign"]["precision"] == "float32"
    plain = load_suite(_suite(tmp_path))
    camp = plain.campaign(entry(plain), "ideal", ["pid"])
    assert camp.scenario.spec.simulation.precision == "float64" and "precision" not in camp.raw["campaign"]
    # the command line wins over the file
    over = load_suite(_suite(tmp_path, "float32"), precision="float64")
    assert over.campaign(entry(over), "ideal", ["pid"]).scenario.spec.simulation.precision == "float64"
    allowed = r"suite\.precision: 'float16' \(string\) is not allowed; allowed: 'float64' or 'float32'"
    with pytest.raises(InputError, match=allowed):
        load_suite(_suite(tmp_path, "float16", name="bad.toml"))
    with pytest.raises(InputError, match=allowed):
        load_suite(_suite(tmp_path), precision="float16")


def test_a_float32_suite_refuses_an_entry_on_a_round_earth_naming_it(tmp_path):
    """Every entry of the shipped reentry-v1 is on the flat Earth (float32 is allowed for
    the whole suite); an entry on a round Earth (case 2 moved onto one) is refused with the
    reason, naming the suite's field and the entry, and flies in float64."""
    from rlvsim.scenario import load_scenario, resolve_scenario_path

    shipped = load_suite("reentry-v1")
    assert {load_scenario(e.scenario).spec.earth.model for e in shipped.spec.entry} == {"flat"}
    text = resolve_scenario_path("case2").read_text()
    (tmp_path / "round.toml").write_text(text.replace('[earth]\nmodel = "flat"', '[earth]\nmodel = "round"'))
    suite = load_suite(_suite(tmp_path, "float32", scenario="round.toml"))
    with pytest.raises(InputError) as err:
        suite.campaign(suite.spec.entry[0], "ideal", ["pid"])
    text = str(err.value)
    assert text.startswith(f"{suite.source}: suite.precision: entry[0] ('c2', scenario 'round.toml'): "), text
    assert '"float32" is refused with earth.model = "round"' in text and "resolution of 0.5 m" in text
    round_64 = load_suite(_suite(tmp_path, scenario="round.toml", name="r64.toml"))
    assert round_64.campaign(round_64.spec.entry[0], "ideal", ["pid"]).scenario.spec.earth.model == "round"


@pytest.mark.slow
def test_evaluate_precision_reaches_the_runs_and_the_scorecard_says_it(tmp_path):
    """``rlvsim evaluate --precision float32``: the case flown in 32 bits (its error differs
    from the float64 flight's by the rounding, not more), evaluation.json, the console and
    scorecard.md say so; an unknown value is refused naming the field."""
    from rlvsim.campaign.execute import run_campaign
    from rlvsim.campaign.store import CampaignStore

    path, out = _suite(tmp_path), tmp_path / "out"
    argv = ["evaluate", "--suite", str(path), "--controllers", "pid", "--no-ablation", "--out", str(out)]
    result = runner.invoke(app, [*argv, "--precision", "float32"])
    assert result.exit_code == 0, result.output
    assert "flown in float32" in flat(result.output)
    ev = json.loads((out / "evaluation.json").read_text())
    assert ev["precision"] == "float32" and [c["precision"] for c in ev["cases"]] == ["float32"]
    assert "Flown in float32" in (out / "scorecard.md").read_text()
    suite = load_suite(path)  # the file's own arithmetic: float64
    run_campaign(suite.campaign(suite.spec.entry[0], "ideal", ["pid"]), tmp_path / "64.zarr", workers=0, progress=False)
    errors = []
    for store_path in (out / "stores" / "c2@ideal.zarr", tmp_path / "64.zarr"):
        with CampaignStore.open(store_path) as store:
            errors.append(store.dataset()["max_abs_error_deg"].values)
    e32, e64 = errors
    assert np.all(np.isfinite(e64))
    diff = np.max(np.abs(e32 - e64))
    assert 0 < diff < 1e-3 * np.max(np.abs(e64)), diff
    bad = runner.invoke(app, [*argv, "--precision", "f16"])
    assert bad.exit_code == 2 and "suite.precision: 'f16'" in flat(bad.output)


@pytest.mark.slow
def test_compare_precision_reaches_the_runs_and_the_results_say_it(tmp_path):
    """``rlvsim compare --precision float32``: the runs' files and metrics are float32's
    (within the rounding of float64's, not equal), the table and the report say so."""
    import rlvsim
    from rlvsim.analysis.compare import read_metrics
    from rlvsim.scenario import load_scenario

    sc64 = load_scenario("case2").with_duration(0.2)
    (tmp_path / "c2.toml").write_text(
        re.sub(
            r"(?m)^duration = .*$",
            'duration = { value = 0.2, unit = "s" }',
            Path(sc64.source).read_text(),
        )
    )
    out = tmp_path / "cmp"
    argv = ["compare", str(tmp_path / "c2.toml"), "-c", "pid", "--t-start", "0.05", "--out", str(out)]
    result = runner.invoke(app, [*argv, "--precision", "float32"])
    assert result.exit_code == 0, result.output
    assert "flown in float32" in flat(result.output)
    assert "Flown in float32" in (out / "report.html").read_text()
    with xr.open_dataset(out / "case2_pid.nc") as ds:
        assert ds.attrs["precision"] == "float32"
    m32 = read_metrics(out / "metrics.csv")
    m64 = rlvsim.compare([sc64], ["pid"], t_start=0.05)
    assert m64.attrs["precision"] == {"case2": "float64"}
    a, b = m32["rms_error"].to_numpy(), m64["rms_error"].to_numpy()
    assert not np.array_equal(a, b)
    np.testing.assert_allclose(a, b, rtol=1e-3)
    bad = runner.invoke(app, [*argv, "--precision", "float16"])
    assert bad.exit_code == 2 and "--precision 'float16'; allowed: float64, float32" in flat(bad.output)

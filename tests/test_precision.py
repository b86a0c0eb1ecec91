"""The float32 mode (``rlvsim.sim.precision``, ``simulation.precision``): one program,
traced in 32 bits, flown from ``rlvsim.simulate`` and from the campaign kernel, its records
widened on the host; and how far it lies from float64."""

from __future__ import annotations

import numpy as np
import pytest

from rlvsim.scenario import load_scenario
from rlvsim.sim.run import simulate


@pytest.fixture(scope="module")
def case2():
    sc = load_scenario("case2").with_duration(2.0)
    return sc, simulate(sc, "pid"), simulate(sc.with_precision("float32"), "pid")


_LOWERED = """
from rlvsim._pytree import replace
from rlvsim.scenario import load_scenario
from rlvsim.sim.closed_loop import _run_compiled
from rlvsim.sim.precision import arithmetic, to_run
from rlvsim.sim.prepare import prepare

loop = replace(prepare(load_scenario("case2").with_duration(0.1).with_precision("float32"), "cafhc"), meta=None)
with arithmetic("float32"):
    text = _run_compiled.lower(to_run(loop, "float32")).as_text()
again = _run_compiled.lower(replace(loop, spec=loop.spec._replace(precision="float64"))).as_text()
print("f32" in text, "f64" in text or "i64" in text, "f64" in again, "f32" in again)
"""


def test_a_float32_loop_is_a_32_bit_program_and_float64_stays_64_bit():
    """Traced under ``arithmetic("float32")`` with its inputs cast, the whole run's program
    holds no 64-bit type: no constant of the code, table or state is left in float64,
    though the set-up (``prepare``) has traced the same code in float64 before; and the
    float64 program traced after it holds no 32-bit float. In a fresh process: in a long
    one (the whole test suite on one worker) the float32 program has been seen to keep the
    US76 tables as float64 constants, a known defect (docs/precision.md)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _LOWERED], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "False", "True", "False"], done.stdout + done.stderr


def test_float32_flies_the_case_as_float64_does_to_its_digits(case2):
    """Case 2 with PID, 2 s: completed in both; attitude within 1e-3 deg (2 s measured
    4e-5), altitude within 1 m (0.04), the records widened to float64 on the host."""
    _, r64, r32 = case2
    assert r32.status == r64.status == 0
    ds64, ds32 = r64.dataset, r32.dataset
    for v in ("roll", "pitch", "yaw", "alpha", "beta"):
        assert ds32[v].dtype == np.float64
        diff = float(abs(ds32[v] - ds64[v]).max())
        assert 0 < diff < 1e-3, (v, diff)  # not the float64 run again, and close to it
    assert float(abs(ds32["altitude"] - ds64["altitude"]).max()) < 1.0


def test_a_float32_campaign_batch_matches_float64_to_its_digits():
    """The campaign kernel flies the batch in 32 bits and reduces its metrics in 64."""
    from rlvsim.campaign.kernel import CampaignKernel
    from rlvsim.campaign.spec import campaign_from_dict

    def kernel(precision):
        table = {
            "campaign": {
                "name": "p",
                "scenario": "case2_mismatch",
                "runs": 2,
                "seed": 1,
                "controllers": ["pid"],
                "duration": {"value": 1.0, "unit": "s"},
                "precision": precision,
            },
            "output": {"metrics_start": {"value": 0.5, "unit": "s"}},
            "dispersion": [
                {
                    "target": "vehicle.aero.Cm_alpha",
                    "mode": "relative",
                    "distribution": "uniform",
                    "low": -20.0,
                    "high": 20.0,
                    "unit": "percent",
                }
            ],
        }
        return CampaignKernel(campaign_from_dict(table), "pid")

    draws = np.array([[-0.1], [0.15]])
    out = {p: kernel(p)(draws, np.arange(2)) for p in ("float64", "float32")}
    e64, e32 = out["float64"]["error"], out["float32"]["error"]
    assert e32.dtype == np.float64 and np.all(out["float32"]["status"] == 0)
    assert 0 < np.max(np.abs(e32 - e64)) < np.radians(1e-3)
    for k, v in out["float64"]["metrics"].items():
        np.testing.assert_allclose(out["float32"]["metrics"][k], v, rtol=1e-2, atol=1e-6, err_msg=k)


def test_an_unknown_precision_is_refused_with_the_allowed_ones():
    from rlvsim.config import InputError

    with pytest.raises(InputError, match="allowed: float64, float32"):
        load_scenario("case2").with_precision("float16")


def test_float32_on_a_round_earth_is_refused_naming_the_field_and_the_reason(tmp_path):
    """A round Earth's inertial position has a 32-bit resolution of 0.5 m (docs/precision.md:
    the NESC cases end hundreds of feet off): refused in a file and from the command line."""
    from rlvsim.config import InputError, load_toml
    from rlvsim.scenario import resolve_scenario_path, scenario_from_dict

    path = resolve_scenario_path("nesc_case_01")
    data = load_toml(path)
    with pytest.raises(InputError, match=r'simulation.precision: "float32" is refused with earth.model = "wgs84"'):
        scenario_from_dict(
            {**data, "simulation": {**data["simulation"], "precision": "float32"}},
            base_dir=path.parent,
            source="f.toml",
        )
    with pytest.raises(InputError, match='allowed: precision = "float64", or earth.model = "flat"'):
        load_scenario("nesc_case_01").with_precision("float32")
    assert load_scenario("case2").with_precision("float32").spec.simulation.precision == "float32"  # flat: allowed


def test_the_pages_accuracy_tables_are_the_measurement_on_record():
    """docs/precision.md's tables are ``python -m benchmarks.precision_accuracy --markdown``
    of the result it cites (benchmarks/results/precision.json)."""
    import json
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    from benchmarks.precision_accuracy import markdown

    result = json.loads((root / "benchmarks" / "results" / "precision.json").read_text())
    assert markdown(result) in (root / "docs" / "precision.md").read_text()


def test_a_campaign_takes_its_precision_from_the_file_or_the_command_line():
    """``[campaign] precision`` (here given as ``rlvsim campaign run --precision`` gives it)
    sets the runs' arithmetic; an unknown one names the field and the allowed values."""
    from rlvsim.campaign.spec import load_campaign
    from rlvsim.config import InputError

    assert load_campaign("case2_dispersed").scenario.spec.simulation.precision == "float64"
    camp = load_campaign("case2_dispersed", runs=2, precision="float32")
    assert camp.scenario.spec.simulation.precision == "float32"
    assert camp.raw["campaign"]["precision"] == "float32"  # what the workers receive
    with pytest.raises(InputError, match=r"campaign\.precision"):
        load_campaign("case2_dispersed", precision="float16")


def test_a_float32_campaign_traces_its_kernel_once_not_once_per_chunk(monkeypatch):
    """``arithmetic`` clears JAX's caches on its way in and out: a float32 kernel called in
    it for every chunk traced its run (and its float64 reduction) again each time, seconds
    per chunk. The float32 program is compiled once per batch shape and reused: three
    chunks, one trace of each, and a chunk flown again gives the same bits."""
    import rlvsim.campaign.kernel as kmod
    from rlvsim.campaign.spec import campaign_from_dict

    traces = {"run": 0, "reduce": 0}

    def counted(name, fn):
        def traced(*args, **kwargs):
            traces[name] += 1
            return fn(*args, **kwargs)

        return traced

    monkeypatch.setattr(kmod, "run_loop_of", counted("run", kmod.run_loop_of))
    monkeypatch.setattr(kmod, "run_metrics", counted("reduce", kmod.run_metrics))
    table = {
        "campaign": {
            "name": "p",
            "scenario": "case2",
            "runs": 6,
            "seed": 1,
            "controllers": ["pid"],
            "duration": {"value": 0.1, "unit": "s"},
            "precision": "float32",
        },
        "output": {"metrics_start": {"value": 0.05, "unit": "s"}},
        "dispersion": [
            {
                "target": "initial.roll",
                "mode": "offset",
                "distribution": "uniform",
                "low": -1.0,
                "high": 1.0,
                "unit": "deg",
            }
        ],
    }
    kernel = kmod.CampaignKernel(campaign_from_dict(table), "pid")
    draws = np.radians(np.linspace(-1.0, 1.0, 6)).reshape(6, 1)
    outs = [kernel(draws[i : i + 2], np.arange(i, i + 2), pad_to=2) for i in (0, 2, 4)]
    assert traces == {"run": 1, "reduce": 1}, traces  # was 3 and 3
    again = kernel(draws[:2], np.arange(2), pad_to=2)
    np.testing.assert_array_equal(again["error"], outs[0]["error"])
    assert outs[0]["error"].dtype == np.float64 and not np.array_equal(outs[0]["error"], outs[1]["error"])

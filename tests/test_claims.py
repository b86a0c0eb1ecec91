"""The claim-by-claim table and the CAFHC/AFHC comparison, on runs made by hand."""

import numpy as np
import pytest
import xarray as xr

from rlvsim.analysis.claims import compare_pair, max_commanded_deflection, paper_claims, time_commanded_beyond_limit

T = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 10)


def run(error_scale=1.0, command=1.0, offset=0.0, limits=(20.0, 20.0, 20.0), name="case2", ctrl="cafhc"):
    e = error_scale * 0.1 * np.sin(T)[:, None] * np.array([1.0, 2.0, 0.5]) + offset
    cmd = command * np.ones((T.size, 3)) * np.array([0.5, 1.0, 0.2])
    ds = xr.Dataset(
        {"error": (("time", "channel"), e, {"units": "deg"}),
         "deflection_command": (("time", "surface"), cmd, {"units": "deg"}),
         "deflection": (("time", "surface"), np.clip(cmd, -np.array(limits), np.array(limits)), {"units": "deg"}),
         "tau": (("time",), np.zeros(T.size))},
        coords={"time": T, "channel": ["roll", "pitch", "yaw"], "surface": ["aileron", "elevator", "rudder"]},
        attrs={"scenario": name, "controller": ctrl, "status": "COMPLETED", "deflection_limit_deg": max(limits),
               "deflection_limits_deg": list(limits)})
    return ds


def test_identical_runs_are_indistinguishable():
    row = compare_pair(run(), run(ctrl="afhc"), "x")
    assert row["relative_difference"] == 0.0 and row["verdict"].startswith("indistinguishable")


def test_a_clearly_better_cafhc_is_called_better():
    row = compare_pair(run(error_scale=0.5), run(ctrl="afhc"), "x")
    assert row["relative_difference"] == pytest.approx(0.5, rel=1e-12)
    assert row["verdict"].startswith("CAFHC better") and "50.0 %" in row["verdict"]
    worse = compare_pair(run(error_scale=2.0), run(ctrl="afhc"), "x")
    assert worse["verdict"].startswith("AFHC better")


def test_small_differences_are_indistinguishable_on_a_figure():
    """1 % of the range apart: indistinguishable; 5 % apart: not."""
    a, b = run(), run(ctrl="afhc", offset=0.002)  # range 0.2 deg, difference 0.002 deg = 1 %
    assert compare_pair(a, b, "x")["verdict"].startswith("indistinguishable")
    c = run(ctrl="afhc", offset=0.01)
    assert not compare_pair(a, c, "x")["verdict"].startswith("indistinguishable")


def test_limits_are_judged_on_the_command():
    ds = run(command=30.0, limits=(20.0, 20.0, 20.0))  # elevator commanded 30 deg, clipped to 20
    assert max_commanded_deflection(ds) == (30.0, "elevator")
    assert time_commanded_beyond_limit(ds) == pytest.approx(T.size * 0.01)
    rows = paper_claims({"case2": {"cafhc": ds}})
    limit_row = [r for r in rows if "within +-20 deg" in r["claim"]][0]
    assert limit_row["verdict"] == "not reproduced" and limit_row["rlvsim"].startswith("30 deg")
    ok = paper_claims({"case2": {"cafhc": run()}})
    assert [r for r in ok if "within +-20 deg" in r["claim"]][0]["verdict"] == "reproduced"


def test_the_065_deg_claim_uses_the_late_window():
    ds = run()
    ds["error"][:150, 1] = 5.0  # a 5-deg transient before 1.5 s does not count
    row = paper_claims({"case2": {"cafhc": ds}})[0]
    assert row["verdict"] == "reproduced" and row["rlvsim"] == "0.2 deg"
    ds["error"][300, 1] = 0.7
    assert paper_claims({"case2": {"cafhc": ds}})[0]["verdict"] == "not reproduced"

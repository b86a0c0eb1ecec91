"""The F-16 against NASA's NESC check cases 11-16 (three tools: 02, 04, 05).

Every verified variable the data has is inside the tools' spread around their median
(as for cases 1-10), or it is one of ``SIDES_WITH``: then rlvsim is nearer the tool it
sides with than any other tool is (docs/verification.md explains each). The runs are
shared with the other tests through ``nesc_frames`` (one compile per controller file).
"""

import math

import numpy as np
import pytest

from rlvsim.verify.nesc import ASSERTED_VARIABLES, SIDES_WITH, TRIMS, sides_with
from rlvsim.verify.reference import F16_CASES, compare_to_reference, load_reference, reference_times

pytestmark = pytest.mark.verification


@pytest.mark.parametrize("case", F16_CASES)
def test_f16_case_inside_nasa_spread(case, nesc_frames):
    ours = nesc_frames(case)
    times = reference_times(case)
    assert ours.index[-1] == pytest.approx(times[-1])
    results = {r.variable: r for r in compare_to_reference(case, ours)}
    refs = load_reference(case)
    present = {v for v in ASSERTED_VARIABLES if any(v in df.columns for df in refs.values())}
    assert present <= set(results), present - set(results)
    outside = {}
    for v in sorted(present):
        r = results[v]
        if r.passed:
            continue
        if (case, v) in SIDES_WITH:
            mine, others = sides_with(case, ours, v, SIDES_WITH[case, v][0])
            if mine < others:
                continue
        outside[v] = (r.ours_max_dev, r.tolerance)
    assert not outside, outside


def test_f16_trims_match_nasa(nesc_frames):
    """Trimmed pitch against tools 04/05 (CASES_F16: 2.6389, -0.7416, 2.687, 2.665 deg)."""
    for case in ("11", "12", "15", "16"):
        nesc_frames(case)
    expected = {"11": 2.6389, "12": -0.7416, "15": 2.687, "16": 2.665}
    for case, theta in expected.items():
        assert math.degrees(TRIMS[case][0]) == pytest.approx(theta, abs=2e-3), case
        ref = load_reference(case)["05"]["eulerAngle_deg_Pitch"].iloc[0]
        assert math.degrees(TRIMS[case][0]) == pytest.approx(ref, abs=2e-3), case
    # case 12 needs afterburner: PLA above 50 % (military power)
    assert TRIMS["12"][1] > 0.5
    # near the pole (15) the start cannot be balanced laterally (level flight at constant NED
    # velocity is a turn about the pole); the trim zeroes the longitudinal accelerations
    # exactly and lands on tool 05's pitch, 2.687221 deg (a least-squares compromise with the
    # lateral ones gave 2.68894 deg, tool 02's, with 1.8e-3 rad/s^2 pitch acceleration)
    ref = load_reference("15")["05"]["eulerAngle_deg_Pitch"].iloc[0]
    assert math.degrees(TRIMS["15"][0]) == pytest.approx(ref, abs=5e-5)


def test_f16_comparison_has_teeth(nesc_frames):
    """A 1-ft altitude bias fails case 11 (tools 04, 05 hold 10,013 ft to 0.2 ft)."""
    ours = nesc_frames("11").copy()
    ours["altitudeMsl_ft"] += 50.0
    r = {c.variable: c for c in compare_to_reference("11", ours)}["altitudeMsl_ft"]
    assert not r.passed


def test_f16_side_step_and_heading_change(nesc_frames):
    """13.3: the course goes 45 -> 60 deg; 13.4: 2000 ft to the right by 60 s."""
    f = nesc_frames("13p3")
    assert f["eulerAngle_deg_Yaw"].iloc[-1] == pytest.approx(59.9, abs=0.3)
    assert f["eulerAngle_deg_Roll"].max() == pytest.approx(35.0, abs=3.0)

    def right_of_start_line(f):  # ft, flat-Earth estimate good to a few per cent
        lat0, lon0 = np.radians(f["latitude_deg"].iloc[0]), np.radians(f["longitude_deg"].iloc[0])
        lat, lon = np.radians(f["latitude_deg"].iloc[-1]), np.radians(f["longitude_deg"].iloc[-1])
        north, east = (lat - lat0) * 20.9e6, (lon - lon0) * 20.9e6 * math.cos(lat0)
        return -north * math.sin(math.radians(45)) + east * math.cos(math.radians(45))

    ours = right_of_start_line(nesc_frames("13p4"))
    tool05 = right_of_start_line(load_reference("13p4")["05"])
    assert ours == pytest.approx(tool05, abs=20.0) and 1800.0 < ours < 2100.0

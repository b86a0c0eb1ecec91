"""The HL-20 flies (scenario hl20_glide, docs/hl20.md): it trims at the scenario's start,
and short closed loops with PID and NDI complete and track the roll step (every shipped
controller over the whole scenario: docs/hl20.md). Slow: tests/conftest.py SLOW_FILES."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlvsim.scenario import load_scenario
from rlvsim.sim.status import Status

D2R = math.pi / 180.0


def test_the_scenario_start_is_the_trim():
    """Mode forces (moments and the normal forces balanced, level, wings level): alpha and
    elevator are the scenario's initial values; the glider decelerates (V_dot free)."""
    from rlvsim.sim.trim import trim

    point = trim("hl20_glide", mode="forces")
    sc = load_scenario("hl20_glide")
    assert point.mach == pytest.approx(0.8, rel=1e-9) and point.altitude == pytest.approx(5000.0)
    assert point.alpha == pytest.approx(sc.spec.initial.alpha, abs=1e-5 * D2R)
    assert point.controls["elevator"] == pytest.approx(sc.spec.initial.deflections[1], abs=1e-5 * D2R)
    assert abs(point.controls["aileron"]) < 1e-9 and abs(point.controls["rudder"]) < 1e-9
    assert max(abs(v) for v in point.residual.values()) < 1e-8
    assert -6.0 < point.derivatives["V_dot"] < -4.0  # drag over mass at L/D ~ 2 in level flight


def _short(seconds: float = 1.5):
    return load_scenario("hl20_glide").with_duration(seconds)


@pytest.mark.parametrize("controller", ["pid", "ndi"])
def test_short_closed_loops_complete_and_follow_the_roll_step(controller):
    """1.5 s: the 5-deg roll step from 0.5 s (prefiltered, 4 rad/s) is on its way; the
    pitch stays at the trim before the doublet (1.5 s)."""
    from rlvsim import simulate

    r = simulate(_short(), controller)
    assert r.status == Status.COMPLETED, r.status
    ds = r.dataset
    assert ds["roll"].attrs["units"] == "deg" and ds["pitch"].attrs["units"] == "deg"
    roll = np.asarray(ds["roll"])  # deg (the dataset is in degrees)
    pitch = np.asarray(ds["pitch"])
    t = np.asarray(ds["time"])
    assert abs(roll[t <= 0.5]).max() < 0.05  # trimmed: nothing moves before the step
    # the command is the 5-deg step through the prefilter (wn 4 rad/s, zeta 0.8), by hand:
    # 5 (1 - exp(-zeta wn tau) (cos(wd tau) + zeta wn / wd sin(wd tau))), wd = wn sqrt(1 - zeta^2)
    tau = np.clip(t - 0.5, 0.0, None)
    wn, zeta = 4.0, 0.8
    wd = wn * math.sqrt(1.0 - zeta**2)
    step = 5.0 * (1.0 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta * wn / wd * np.sin(wd * tau)))
    np.testing.assert_allclose(np.asarray(ds["command"])[:, 0], step, atol=1e-9)
    assert step[-1] > 4.9  # the step is nearly complete at 1.5 s: the roll must have moved
    assert abs(roll - step).max() < 1.0  # following it (without control the roll stays at 0)
    assert abs(pitch - 3.87516).max() < 0.5
    mach = np.asarray(ds["mach"])
    assert 0.77 < mach[-1] < 0.8  # it glides and decelerates, inside the envelope

"""Bad controller input is refused with a message naming the field."""

import copy

import pytest
from typer.testing import CliRunner

from rlvsim.cli import app
from rlvsim.config import InputError, load_toml
from rlvsim.scenario import resolve_scenario_path, scenario_from_dict
from rlvsim.sim.run import closed_loop_spec, controller_params

CASE2 = load_toml(resolve_scenario_path("case2"))


def _error(mutate) -> str:
    d = copy.deepcopy(CASE2)
    mutate(d)
    with pytest.raises(InputError) as info:
        sc = scenario_from_dict(d, source="case.toml")
        closed_loop_spec(sc)
        controller_params(sc, "cafhc")
    return str(info.value)


def test_unstable_gains_refused():
    msg = _error(lambda d: d["cafhc"].update(k2={"value": [40.0, -25.0, 30.0], "unit": "1/s2"}))
    assert "cafhc.k1, cafhc.k2: p(s) = s^2 + k1 s + k2 must be Hurwitz; channel 1" in msg
    assert "allowed: k1 > 0 and k2 > 0" in msg


def test_rx_not_above_r0_refused():
    msg = _error(lambda d: d["cafhc"].update(R0={"value": 12.0, "unit": "deg"}))
    assert "cafhc.R0: must be smaller than cafhc.Rx" in msg and "allowed: 0 <= R0 < Rx" in msg


def test_non_positive_sample_rate_refused():
    msg = _error(lambda d: d["controller"].update(sample_rate={"value": 0.0, "unit": "Hz"}))
    assert "controller.sample_rate: 0.0 Hz is out of range; allowed: > 0" in msg
    msg = _error(lambda d: d["controller"].update(sample_rate={"value": 300.0, "unit": "Hz"}))
    assert "controller.sample_rate: the sample period must be a whole multiple of simulation.step" in msg


def test_unknown_controller_refused():
    sc = scenario_from_dict(copy.deepcopy(CASE2))
    allowed = "allowed: none, cafhc, afhc, backstepping, daveml, lqr, ndi, pid, smc"
    with pytest.raises(InputError, match=f"unknown controller 'mpc'; {allowed}"):
        controller_params(sc, "mpc")
    result = CliRunner().invoke(app, ["run", "case2", "--controller", "mpc"])
    assert result.exit_code == 2 and allowed in result.output


def test_registry_finds_the_controller_modules():
    from rlvsim.control.registry import controller_names, controllers

    assert controller_names() == ("none", "cafhc", "afhc", "backstepping", "daveml", "lqr", "ndi", "pid", "smc")
    assert controllers()["afhc"].__module__ == "rlvsim.control.afhc"

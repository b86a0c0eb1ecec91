"""The non-ideal components' framework: the registry, the chain in the one loop, the
scenario's and the campaign's ``[realism]``, and the ideal flight left untouched."""

from __future__ import annotations

import numpy as np
import pytest

from rlvsim.config import InputError, load_toml
from rlvsim.realism import components
from rlvsim.scenario.build import load_scenario, resolve_scenario_path, scenario_from_dict


def _case2(duration=0.2, **sections):
    path = resolve_scenario_path("case2")
    d = load_toml(path)
    d["simulation"]["duration"] = {"value": duration, "unit": "s"}
    d.update(sections)
    return scenario_from_dict(d, base_dir=path.parent, source=str(path))


def test_every_component_has_a_stage_a_section_and_its_own_stream():
    table = components()
    assert {
        "gyro",
        "navigation",
        "deflection_sensor",
        "actuator",
        "faults",
        "computation",
        "density",
        "turbulence",
        "gust",
    } <= set(table)
    streams = [cls.stream() for cls in table.values()]
    assert len(set(streams)) == len(streams) and 0 not in streams  # 0 is [measurement]'s own PRNGKey(seed)
    for key, cls in table.items():
        assert cls.key == key and cls.Section is not None
        assert cls.__doc__ and cls.__module__.startswith("rlvsim.realism.")


def test_an_ideal_flight_has_no_chain_and_an_empty_realism_table_is_ideal():
    from rlvsim.sim.prepare import prepare

    assert prepare(_case2(), "pid").realism is None
    assert prepare(_case2(realism={}), "pid").realism is None
    assert prepare(_case2(realism={"seed": 4}), "pid").realism is None


def test_an_unknown_component_is_refused_with_the_allowed_keys():
    with pytest.raises(InputError) as err:
        _case2(realism={"gyros": {}})
    text = str(err.value)
    assert "realism.gyros" in text and "unknown key" in text and "gyro" in text and "turbulence" in text


def test_with_realism_names_the_field_it_was_given_for():
    sc = load_scenario("case2")
    with pytest.raises(InputError) as err:
        sc.with_realism({"gyro": {"sample_rate": {"value": 100, "unit": "deg"}}}, "suite.toml", "levels.flight")
    assert "suite.toml: invalid input" in str(err.value)
    assert "levels.flight.gyro.sample_rate" in str(err.value)
    with pytest.raises(InputError, match="levels.flight: must be a table"):
        sc.with_realism(["gyro"], "suite.toml", "levels.flight")


def test_a_controller_that_sets_the_air_mass_inputs_is_told_it_is_not_its_part():
    from rlvsim._pytree import replace
    from rlvsim.dynamics.rigid_body import plant_input
    from rlvsim.sim.controller_errors import check_step_output

    class Bad:
        name = "bad"

        def step(self, params, state, t, meas, ref):  # pragma: no cover - only its line is reported
            pass

    u = replace(plant_input(), gust_velocity_B=np.zeros(3))
    with pytest.raises(Exception, match="gust_velocity_B is set by the simulation's environment"):
        check_step_output((None, u, {}), Bad())


def test_measured_values_are_recorded_beside_the_true_ones_and_the_error_is_the_true_one():
    import rlvsim

    noise = {"attitude_noise_std": {"value": [0.05, 0.05, 0.05], "unit": "deg"}, "seed": 3}
    r = rlvsim.simulate(_case2(0.05, measurement=noise), "pid")
    ds = r.dataset
    assert r.completed
    for name in ("measured_attitude", "measured_body_rate", "measured_euler_rates", "measured_deflection"):
        assert name in ds and ds[name].attrs["units"] in ("deg", "deg/s")
    seen_minus_true = (ds["measured_attitude"] - ds["attitude"]).values
    assert 0.02 < np.std(seen_minus_true) < 0.08  # the 0.05-deg noise the controller read ...
    np.testing.assert_allclose(
        ds["error"].values, (ds["command"] - ds["attitude"]).values, atol=1e-12
    )  # ... not judged


def test_a_campaign_replaces_the_scenario_realism_and_refuses_two_sources_of_faults():
    from rlvsim.campaign.spec import campaign_from_dict

    base = {"campaign": {"name": "c", "scenario": "case2", "runs": 2, "seed": 1, "controllers": ["pid"]}}
    c = campaign_from_dict({**base, "realism": {"computation": {"delay": {"value": 0.002, "unit": "s"}}}})
    assert c.scenario.spec.realism.computation is not None
    with pytest.raises(InputError, match=r"realism\.computation"):
        campaign_from_dict({**base, "realism": {"computation": {"delay": {"value": 2, "unit": "deg"}}}})
    faults = [{"surface": "elevator", "kind": "stuck", "start": {"value": 1.0, "unit": "s"}}]
    fault = [
        {
            "surface": "aileron",
            "kind": "stuck",
            "onset": {"distribution": "uniform", "unit": "s", "low": 1.0, "high": 2.0},
        }
    ]
    with pytest.raises(InputError, match="fault: the base scenario's"):
        campaign_from_dict({**base, "realism": {"faults": faults}, "fault": fault})


def test_actuator_activity_against_hand_computed_signals():
    from rlvsim.sim.metrics import actuator_activity

    t = np.arange(0.0, 2.01, 0.01)
    ramp = np.clip(20.0 * (t - 0.5), 0.0, 20.0)  # 20 deg/s from 0.5 s to 1.5 s, then held
    defl = np.stack([ramp, 0.5 * ramp, np.zeros_like(t)], axis=1)  # aileron at its 20 deg/s limit, elevator at half
    cmd = np.zeros_like(defl)
    cmd[:, 0] = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)  # chattering: 2 deg per record interval
    valid = np.ones(t.size, bool)
    valid[-1] = False  # the last sample after a failure: not counted
    m = {k: np.asarray(v) for k, v in actuator_activity(t, valid, defl, cmd, np.array([20.0, 20.0, np.inf])).items()}
    assert m["time_at_rate_limit_s"][0] == pytest.approx(1.0, abs=1e-9)
    assert m["time_at_rate_limit_s"][1] == 0.0 and m["time_at_rate_limit_s"][2] == 0.0
    assert m["total_variation_deg"][0] == pytest.approx(2.0 * (t.size - 2))  # intervals with two valid ends
    assert m["total_variation_deg"][1] == 0.0


def test_the_navigation_attitude_comes_before_the_gyros_and_measurement_last():
    from rlvsim.sim.prepare import prepare

    sc = _case2(
        realism={"deflection_sensor": {}, "gyro": {}, "navigation": {}},
        measurement={"attitude_noise_std": {"value": [0.01, 0.01, 0.01], "unit": "deg"}},
    )
    loop = prepare(sc, "pid")
    assert [c.key for c in loop.realism.parts] == ["navigation", "gyro", "deflection_sensor", "measurement"]


# --- switched off: built, drawing its numbers, not acting ------------------------------

_GUST = {
    "amplitude": {"value": [0.0, 2.0, 10.0], "unit": "m/s"},
    "length": {"value": 100.0, "unit": "m"},
    "start": {"value": 0.02, "unit": "s"},
}
_NOISY = {"angle_random_walk": {"value": 50.0, "unit": "deg/h^0.5"}, "turn_on_bias": {"value": 500.0, "unit": "deg/h"}}


def _true_path(sc):
    import rlvsim

    r = rlvsim.simulate(sc, "pid")
    assert r.completed
    ds = r.dataset
    return {k: ds[k].values for k in ("attitude", "body_rate", "deflection", "deflection_command") if k in ds}, ds


def _same_bits(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _same_to_rounding(a: dict, b: dict, rel: float = 1e-13):
    """Equal to within ``rel`` of each record's largest value: two different programs (here
    one with switched-off components in it, one without them) are free to differ in which
    multiply-adds XLA:CPU fuses into FMA instructions, so they agree to the last bits, not
    always in them (docs/benchmarks.md)."""
    assert a.keys() == b.keys()
    for k in a:
        scale = float(np.max(np.abs(b[k])))
        np.testing.assert_allclose(a[k], b[k], rtol=0.0, atol=rel * scale, err_msg=k)


def test_a_switched_off_component_passes_its_input_through():
    """Measurement and command components switched off (``off``) fly the flight without
    them, to rounding (the ulps of a different program), and the turbulence that stays on
    draws the same numbers; the gyro's records are NaN (it did not act). Switched on, they
    change the flight by far more."""
    on = {
        "gust": _GUST,
        "turbulence": {"intensity": "severe"},
        "gyro": _NOISY,
        "computation": {"delay": {"value": 0.004, "unit": "s"}},
    }
    with_off, ds = _true_path(_case2(0.3, realism={**on, "off": ["gyro", "computation"]}))
    without, _ = _true_path(_case2(0.3, realism={"gust": _GUST, "turbulence": {"intensity": "severe"}}))
    _same_to_rounding(with_off, without)
    assert np.all(np.isnan(ds["gyro_bias"].values))
    acting, _ = _true_path(_case2(0.3, realism=on))
    assert np.max(np.abs(acting["deflection_command"] - without["deflection_command"])) > 1e-6


def test_every_component_switched_off_is_the_ideal_flight_bit_for_bit():
    """The environment's inputs of switched-off components are the neutral ones (no gust,
    density factor 1): the flight is the ideal one, bit for bit."""
    table = {
        "density": {
            "altitudes": {"value": [0.0, 50.0], "unit": "km"},
            "sigma": {"value": [5.0, 20.0], "unit": "percent"},
            "correlation_length": {"value": 1.0, "unit": "km"},
        },
        "turbulence": {"intensity": "severe"},
        "navigation": {
            "error_std": {"value": [1.0, 1.0, 1.0], "unit": "deg"},
            "correlation_time": {"value": [10.0, 10.0, 10.0], "unit": "s"},
        },
        "deflection_sensor": {
            "noise_std": {"value": [0.5, 0.5, 0.5], "unit": "deg"},
            "delay": {"value": 0.004, "unit": "s"},
        },
    }
    off, _ = _true_path(_case2(0.3, realism={**table, "off": list(table)}))
    ideal, _ = _true_path(_case2(0.3))
    _same_bits(off, ideal)


def test_a_plant_stage_component_switched_off_leaves_the_plant_as_the_vehicle_file_gives_it():
    import jax

    from rlvsim.sim.prepare import prepare

    act = {
        "natural_frequency": {"value": [8.0, 8.0, 8.0], "unit": "Hz"},
        "damping": {"value": [0.7, 0.7, 0.7], "unit": "1"},
    }
    off = prepare(_case2(realism={"actuator": act, "gust": _GUST, "off": ["actuator"]}), "pid").plant
    ideal = prepare(_case2(), "pid").plant
    assert prepare(_case2(realism={"actuator": act}), "pid").plant.vehicle.actuators.natural_frequency is not None
    assert jax.tree_util.tree_structure(off) == jax.tree_util.tree_structure(ideal)
    for a, b in zip(jax.tree_util.tree_leaves(off), jax.tree_util.tree_leaves(ideal), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "off, message",
    [
        (["wind"], "unknown component 'wind'"),
        (["gyro"], "its section [realism.gyro] is not given"),
        (["gust", "gust"], "named twice"),
    ],
)
def test_off_names_components_given_in_the_table(off, message):
    with pytest.raises(InputError) as err:
        _case2(realism={"gust": _GUST, "off": off})
    assert "realism" in str(err.value) and message in str(err.value)

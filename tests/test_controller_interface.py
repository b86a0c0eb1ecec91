"""The controller interface: a user's controller by path, parameters by section or file,
helpful errors, the registry, and rlvsim.compare."""

import functools
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

import rlvsim
from rlvsim.cli import app
from rlvsim.config import InputError, load_toml
from rlvsim.control.registry import GROUP, controllers, resolve
from rlvsim.scenario import load_scenario, resolve_scenario_path, scenario_from_dict
from rlvsim.sim.run import controller_params, simulate

runner = CliRunner()

USER_CONTROLLER = textwrap.dedent('''
    import dataclasses
    from typing import ClassVar

    import jax.numpy as jnp

    from rlvsim import pytree_dataclass
    from rlvsim.config import Q, Strict
    from rlvsim.control.base import attitude_of
    from rlvsim.dynamics.rigid_body import plant_input


    class HoldParameters(Strict):
        gain: Q("dimensionless")          # required: no default
        rate_gain: Q("time") = 0.0


    @pytree_dataclass
    class HoldParams:
        gain: float
        rate_gain: float


    @dataclasses.dataclass(frozen=True)
    class Hold:
        """Pitch-only proportional control; counts its samples in its state."""
        name: ClassVar[str] = "hold"
        Parameters: ClassVar[type] = HoldParameters

        @classmethod
        def build(cls, parameters, scenario):
            return cls(), HoldParams(gain=parameters.gain, rate_gain=parameters.rate_gain)

        def init(self, params, meas):
            return jnp.zeros(())

        def step(self, params, state, t, meas, ref):
            e = ref.y - attitude_of(meas)
            u = jnp.array([0.0, params.gain * e[1] + params.rate_gain * (ref.y_dot[1] - meas.euler_rates[1]), 0.0])
            return state + 1.0, plant_input(deflection_command=u), {"samples": state, "pitch_error": e[1]}
''')


@pytest.fixture(scope="module")
def user_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("user") / "hold.py"
    path.write_text(USER_CONTROLLER)
    return path


def short_case2(extra: dict | None = None, duration=3.0):
    d = load_toml(resolve_scenario_path("case2"))
    d["simulation"]["duration"] = {"value": duration, "unit": "s"}
    d.update(extra or {})
    return scenario_from_dict(d, source="short_case2.toml")


@functools.cache
def _user_run(path: str, gain: float):
    sc = short_case2({"controllers": {"hold": {"gain": {"value": gain, "unit": "1"}}}})
    return simulate(sc, f"{path}:Hold")


def test_a_controller_in_a_file_runs_by_path(user_file):
    r = _user_run(str(user_file), -5.0)
    ds = r.dataset
    assert r.completed and r.controller == "hold" and ds.attrs["controller"] == "hold"
    # its own diagnostics are recorded, undeclared ones as they are
    assert ds["samples"].values[-1] == pytest.approx(3000.0)  # 3 s at 1 kHz
    # the command it applied is its gain times the error it saw (records at 100 Hz)
    np.testing.assert_allclose(
        ds.deflection_command.sel(surface="elevator").values,
        -5.0 * ds.error.sel(channel="pitch").values,
        rtol=1e-9,
        atol=1e-12,
    )
    # the simulation recorded the reference and the error for it
    np.testing.assert_allclose(ds.error.values, ds.command.values - ds.attitude.values, atol=1e-9)


def test_a_controller_class_runs_like_its_file(user_file):
    """A class defined in a script or a notebook is given as the class itself: the same run
    as by its path, and named by its ``name``."""
    namespace: dict = {}
    exec(compile(user_file.read_text(), str(user_file), "exec"), namespace)
    sc = short_case2({"controllers": {"hold": {"gain": {"value": -5.0, "unit": "1"}}}})
    by_class = simulate(sc, namespace["Hold"])
    by_path = _user_run(str(user_file), -5.0)
    assert by_class.completed and by_class.controller == "hold"
    np.testing.assert_array_equal(by_class.dataset.attitude.values, by_path.dataset.attitude.values)
    with pytest.raises(InputError, match=r"controller: 3 is not a controller; allowed: a registered name"):
        resolve(3)  # type: ignore[arg-type]


def test_parameters_from_a_separate_file(user_file, tmp_path):
    f = tmp_path / "hold_params.toml"
    f.write_text('gain = { value = -2.0, unit = "1" }\n')
    sc = short_case2()
    ctrl, p = controller_params(sc, f"{user_file}:Hold", params=f)
    assert p.gain == -2.0 and p.rate_gain == 0.0
    ctrl, p = controller_params(sc, f"{user_file}:Hold", params={"gain": {"value": 3, "unit": "1"}})
    assert p.gain == 3.0


def test_unknown_controller_is_refused_with_the_allowed_names():
    with pytest.raises(InputError, match=r"unknown controller 'nope'; allowed: none, cafhc, afhc"):
        controller_params(short_case2(), "nope")
    result = runner.invoke(app, ["run", "case2", "--controller", "nope"])
    assert result.exit_code == 2 and "unknown controller 'nope'" in result.output
    assert "Traceback" not in result.output


def test_missing_file_and_class(user_file, tmp_path):
    with pytest.raises(InputError, match="no such file"):
        resolve(str(tmp_path / "absent.py") + ":X")
    with pytest.raises(InputError, match=r"no class 'Missing'; controller classes there: Hold"):
        resolve(f"{user_file}:Missing")


def test_missing_parameter_section_is_named(user_file):
    with pytest.raises(
        InputError,
        match=r"\[controllers\.hold\]: the scenario has no parameters for controller "
        r"'hold'",
    ):
        controller_params(short_case2(), f"{user_file}:Hold")


def test_wrong_unit_names_the_field(user_file):
    sc = short_case2({"controllers": {"hold": {"gain": {"value": 1.0, "unit": "s"}}}})
    with pytest.raises(InputError) as exc:
        controller_params(sc, f"{user_file}:Hold")
    msg = str(exc.value)
    assert "short_case2.toml: controllers.hold" in msg and "gain" in msg and "unit 's' is not a unit of" in msg


def test_cafhc_reads_its_own_section_and_afhc_falls_back_to_it():
    sc = load_scenario("case2_steps")  # [controllers.cafhc], no [cafhc]
    assert "cafhc" not in sc.aliased and "cafhc" in sc.spec.controllers
    _, pc = controller_params(sc, "cafhc")
    _, pa = controller_params(sc, "afhc")
    assert pc.Rx == pa.Rx == pytest.approx(np.radians(12.0))


def test_shipped_controllers_are_entry_points():
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group=GROUP)}
    assert {"cafhc", "afhc"} <= names
    assert set(names) <= set(controllers())


def test_reference_and_command_are_exclusive():
    d = load_toml(resolve_scenario_path("case2_steps"))
    d["command"] = {"roll": {"amplitude": {"value": 1.0, "unit": "deg"}}}
    with pytest.raises(InputError, match=r"reference: give the attitude reference either as \[reference\] or"):
        scenario_from_dict(d)


def test_compare_returns_the_standard_metrics(user_file, tmp_path):
    from rlvsim.analysis.compare import COLUMNS

    sc = short_case2({"controllers": {"hold": {"gain": {"value": -5.0, "unit": "1"}}}})
    df = rlvsim.compare([sc], [f"{user_file}:Hold"], out=tmp_path)
    assert list(df.columns) == COLUMNS and len(df) == 3
    assert set(df.controller) == {"hold"}
    row = df[df.channel == "pitch"].iloc[0]
    ds = _user_run(str(user_file), -5.0).dataset
    late = np.abs(ds.error.sel(channel="pitch", time=slice(2.0, None)).values)
    assert row.max_abs_error == pytest.approx(late.max())
    assert np.isnan(row.settling_time) and "not a step reference" in row.reason
    for name in ("metrics.csv", "metrics.md", "report.html", "case2_hold.nc", "case2_attitude.png"):
        assert (tmp_path / name).is_file(), name


def test_compare_refuses_a_window_after_the_run():
    from rlvsim.analysis.compare import compare

    with pytest.raises(InputError, match=r"--t-start: the metrics window must start inside the run"):
        compare([short_case2()], ["cafhc"], t_start=5.0)

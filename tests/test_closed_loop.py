"""The one closed loop: every driver flies the same loop and gets the same numbers.

``simulate``, a one-run campaign and ``compare`` give bit-identical histories of the
same scenario and controller; a single run's metrics and the campaign's on-device
reduction agree to 1e-12; the step-at-a-time pieces (``reset``, ``step``, ``observe``)
and the host-chunked run rebuild ``run``'s records bit for bit.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rlvsim._pytree import replace
from rlvsim.campaign.spec import campaign_from_dict
from rlvsim.config import InputError
from rlvsim.scenario import load_scenario
from rlvsim.sim.closed_loop import observe, reset, run, step
from rlvsim.sim.prepare import prepare

DURATION = 0.5


@pytest.fixture(scope="module")
def short():
    return load_scenario("case2").with_duration(DURATION)


@pytest.fixture(scope="module")
def flown(short):
    loop = prepare(short, "pid")
    return loop, run(loop)


def one_run_campaign(scenario_name="case2", controller="pid"):
    """A campaign of one run with one draw, a density-scale offset; the tests hand its
    kernel the value 0, which leaves the plant as ``simulate`` flies it."""
    return campaign_from_dict(
        {
            "campaign": {
                "name": "one",
                "scenario": scenario_name,
                "controllers": [controller],
                "runs": 1,
                "seed": 1,
                "chunk_size": 1,
                "duration": {"value": DURATION, "unit": "s"},
            },
            "output": {"history_interval": {"value": 0.01, "unit": "s"}, "metrics_start": {"value": 0.2, "unit": "s"}},
            "dispersion": [
                {
                    "target": "atmosphere.density_scale",
                    "mode": "offset",
                    "distribution": "uniform",
                    "low": -0.1,
                    "high": 0.1,
                    "unit": "1",
                }
            ],
        },
        source="one-run campaign",
    )


@pytest.fixture(scope="module")
def one_run_kernel():
    """The one-run campaign's kernel with PID, shared: each batch width compiles once per file."""
    from rlvsim.campaign.kernel import CampaignKernel

    return CampaignKernel(one_run_campaign(), "pid")


@pytest.fixture(scope="module")
def single_run_chunk(one_run_kernel):
    """The kernel's chunk of one (the single run's program), flown with the draw 0."""
    return one_run_kernel(np.zeros((1, 1)), np.array([0]), 1)


@pytest.fixture(scope="module")
def simulated(short):
    """``rlvsim.simulate`` of the short scenario with PID."""
    from rlvsim.sim.run import simulate

    return simulate(short, "pid")


def test_simulate_a_one_run_campaign_and_compare_fly_the_same_bits(short, flown, simulated, single_run_chunk):
    from rlvsim.analysis.compare import compare

    loop, rec = flown
    ds = simulated.dataset
    ds_cmp = compare([short], ["pid"], t_start=0.2).runs[short.name]["pid"]
    out = single_run_chunk  # a chunk of one: the single run's program
    assert np.array_equal(out["t"], np.asarray(rec.time))
    for name, ours in (("error", np.asarray(rec.info["error"])), ("deflection", np.asarray(rec.outputs.deflection))):
        assert np.array_equal(out[name][0], ours), name
    for other in (ds, ds_cmp):
        for var in ds.data_vars:
            assert np.array_equal(other[var].values, ds[var].values), var
    assert np.array_equal(ds["error"].values, np.asarray(rec.info["error"]) * (180.0 / np.pi))


def test_batched_lanes_agree_with_each_other_bit_for_bit_and_with_a_single_run_to_round_off(flown, one_run_kernel):
    """Vectorised code rounds differently from one run's: lanes of batches of 4 and 8 are
    the same bits, and differ from the single run by round-off only."""
    loop, rec = flown
    kernel = one_run_kernel
    four = kernel(np.zeros((1, 1)), np.array([0]), 4)["deflection"][0]
    eight = kernel(np.zeros((2, 1)), np.array([0, 1]), 8)["deflection"][0]
    single = np.asarray(rec.outputs.deflection)
    assert np.array_equal(four, eight)
    assert np.allclose(four, single, rtol=1e-12, atol=1e-15)


def test_a_run_and_a_campaign_compute_their_metrics_with_one_function(simulated, single_run_chunk):
    """The single run's metrics table (``analysis.metrics.run_metrics``, from the
    dataset) and the campaign's on-device reduction of the same run, to 1e-12."""
    from rlvsim.analysis.metrics import run_metrics as table_metrics

    out = single_run_chunk
    rows = table_metrics(simulated, t_start=0.2)
    for key, on_device in out["metrics"].items():
        single = np.array([r[key] for r in rows])
        assert np.allclose(single, on_device[0], rtol=1e-12, atol=1e-12), key
    assert rows[1]["max_abs_error_deg"] > 0 and rows[1]["rms_error_deg"] > 0


def test_step_at_a_time_rebuilds_the_run(flown):
    loop, rec = flown
    carry = jax.jit(reset)(loop)
    one = jax.jit(step)
    samples = []
    for k in range(loop.spec.n_blocks * loop.spec.save_every):
        carry, sample = one(loop, carry)
        if k % loop.spec.save_every == 0:
            samples.append(sample)
    carry, last = jax.jit(observe)(loop, carry)
    samples.append(last)
    t = np.array([float(s.time) for s in samples])
    roll = np.array([float(s.outputs.roll) for s in samples])
    assert t.shape == np.asarray(rec.time).shape and np.allclose(t, rec.time, rtol=0, atol=1e-12)
    assert np.allclose(roll, rec.outputs.roll, rtol=0, atol=1e-13)
    assert int(carry.i) == loop.spec.n_blocks * loop.spec.save_every


def test_a_chunked_run_is_the_run(flown):
    loop, rec = flown
    chunked = run(replace(loop, chunk_blocks=7))  # 50 output intervals: 7 chunks of 7, one of 1
    for a, b in zip(jax.tree_util.tree_leaves(rec.outputs), jax.tree_util.tree_leaves(chunked.outputs), strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(rec.time, chunked.time) and int(chunked.status) == int(rec.status) == 0
    with pytest.raises(ValueError, match="chunk_blocks"):
        jax.jit(lambda lp: run(lp).time)(replace(loop, chunk_blocks=7))


def test_the_loop_is_a_pytree_that_vmap_batches(flown):
    """Two plants in one batch: the nominal one flies the unbatched bits' neighbour."""
    loop, rec = flown
    scales = jnp.asarray([1.0, 1.2])
    batched = jax.vmap(lambda s: run(replace(loop, plant=replace(loop.plant, density_scale=s))).outputs.roll)(scales)
    assert batched.shape == (2, rec.time.shape[0])
    assert np.allclose(batched[0], rec.outputs.roll, rtol=0, atol=1e-12)
    assert not np.allclose(batched[1], rec.outputs.roll, rtol=0, atol=1e-9)


def _late_pitch(loop):
    """``density_scale -> pitch at the end of the run`` (rad) through ``loop``."""

    def late_pitch(scale):
        return run(replace(loop, plant=replace(loop.plant, density_scale=scale))).outputs.pitch[-1]

    return late_pitch


@pytest.fixture(scope="module")
def checkpointed_gradient(flown):
    """The reverse-mode gradient of the late pitch through the file's PID run, checkpointed
    (``prepare(..., checkpoint=True)``), compiled once for the tests below."""
    loop, _ = flown
    return jax.jit(jax.grad(_late_pitch(replace(loop, checkpoint=True)))).lower(1.0).compile()


def test_the_loop_is_differentiable(flown, checkpointed_gradient):
    """Reverse mode through the whole run, checkpointed, against a central difference of the
    plain run (the file's short PID run: its forward program, compiled for ``flown``, serves
    the differences). The checkpointed run flies the plain one's history, to rounding."""
    loop, rec = flown
    checkpointed = run(replace(loop, checkpoint=True))
    assert checkpointed.time.shape == rec.time.shape and int(checkpointed.status) == 0
    for name in ("roll", "pitch", "yaw", "omega_BI_B", "alpha", "beta", "deflection"):
        a, b = np.asarray(getattr(checkpointed.outputs, name)), np.asarray(getattr(rec.outputs, name))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.max(np.abs(b)), err_msg=name)
    g = checkpointed_gradient(1.0)
    h = 1e-4
    late_pitch = _late_pitch(loop)
    fd = (late_pitch(1.0 + h) - late_pitch(1.0 - h)) / (2 * h)
    assert np.isfinite(g) and g == pytest.approx(float(fd), rel=1e-4, abs=1e-12)


def test_a_checkpointed_gradient_holds_memory_that_grows_slower_than_the_horizon(flown, checkpointed_gradient):
    """XLA's memory for the checkpointed gradient of a 4 times longer run grows by less than 2
    (the square root of 4): the carry is kept at about 2 sqrt(N) checkpoints and one output
    interval's residuals at a time. Stored for every sample (``checkpoint=False``), the
    residuals grow in proportion to the horizon, and this test fails (the benchmark
    ``gradient`` measures both)."""
    loop, _ = flown
    longer = prepare(load_scenario("case2").with_duration(4 * DURATION), "pid", checkpoint=True)
    compiled = jax.jit(jax.grad(_late_pitch(longer))).lower(1.0).compile()

    def mib(c):
        m = c.memory_analysis()
        return (m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes) / 2**20

    short, long = mib(checkpointed_gradient), mib(compiled)
    assert 0 < short <= long < 2.0 * short, (short, long)
    assert np.isfinite(compiled(1.0))


# --------------------------------------------------------------------------- the design context

LEGACY = """
import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from rlvsim.dynamics.rigid_body import plant_input


@dataclasses.dataclass(frozen=True)
class Old:
    name: ClassVar[str] = "old"
    Parameters: ClassVar = None

    @classmethod
    def build(cls, parameters, scenario):
        return cls(), {"dt": jnp.asarray(1.0 / scenario.spec.controller.sample_rate)}

    def init(self, p, meas):
        return jnp.zeros(())

    def step(self, p, state, t, meas, ref):
        return state, plant_input(), {}
"""

MODEL_BASED = """
import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from rlvsim.control.base import ControllerBase
from rlvsim.dynamics.rigid_body import plant_input


@dataclasses.dataclass(frozen=True)
class Inverse(ControllerBase):
    name: ClassVar[str] = "inverse"

    @classmethod
    def build(cls, parameters, ctx):
        f0, g0 = ctx.attitude_model()
        return cls(), {"g0_inv": jnp.asarray(jnp.linalg.inv(g0)), "dt": ctx.sample_period}

    def init(self, p, meas):
        return jnp.zeros(())

    def step(self, p, state, t, meas, ref):
        e = ref.y - jnp.stack([meas.roll, meas.pitch, meas.yaw])
        edot = ref.y_dot - meas.euler_rates
        u = p["g0_inv"] @ (16.0 * e + 8.0 * edot)
        return state + p["dt"], plant_input(deflection_command=u), {}
"""


def test_a_controller_of_the_old_interface_still_flies_with_a_warning(tmp_path, short):
    f = tmp_path / "old.py"
    f.write_text(LEGACY)
    with pytest.warns(DeprecationWarning, match=r"build\(parameters, ctx\)"):
        loop = prepare(short, f"{f}:Old")
    assert float(loop.cparams["dt"]) == pytest.approx(1e-3)


def test_a_model_based_controller_designs_against_the_context(tmp_path, short):
    from rlvsim.sim.prepare import design_context

    f = tmp_path / "inverse.py"
    f.write_text(MODEL_BASED)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        loop = prepare(short, f"{f}:Inverse")
    ctx = design_context(short, 1e-3)
    f0, g0 = ctx.attitude_model()
    assert np.allclose(np.asarray(loop.cparams["g0_inv"]) @ g0, np.eye(3), atol=1e-9)
    assert ctx.sample_period == 1e-3 and ctx.initial_attitude == pytest.approx(
        (short.spec.initial.roll, short.spec.initial.pitch, short.spec.initial.yaw)
    )
    rec = run(loop)
    assert int(rec.status) == 0
    assert float(rec.controller_state) == pytest.approx(DURATION, rel=1e-9)  # step saw dt at every sample
    assert np.max(np.abs(np.asarray(rec.info["error"]))) < np.radians(2.0)  # the loop is closed: it follows
    assert np.max(np.abs(np.asarray(rec.plant_input.deflection_command))) > 0.0


def test_a_python_if_in_a_users_step_names_their_line(tmp_path, short):
    from rlvsim.sim.run import simulate

    src = MODEL_BASED.replace(
        '        u = p["g0_inv"]', '        if e[0] > 0.0:\n            e = -e\n        u = p["g0_inv"]'
    )
    f = tmp_path / "iffy.py"
    f.write_text(src)
    line = src.splitlines().index("        if e[0] > 0.0:") + 1
    with pytest.raises(InputError) as info:
        simulate(short, f"{f}:Inverse")
    text = str(info.value)
    assert f"iffy.py:{line}" in text and "jnp.where" in text


def test_a_step_returning_two_values_is_the_users_mistake(tmp_path, short):
    from rlvsim.sim.run import simulate

    src = MODEL_BASED.replace(
        'return state + p["dt"], plant_input(deflection_command=u), {}',
        'return state + p["dt"], plant_input(deflection_command=u)',
    )
    f = tmp_path / "two.py"
    f.write_text(src)
    with pytest.raises(
        InputError, match=r"two\.py:\d+: in Inverse\.step: step must return \(state, PlantInput, info\)"
    ):
        simulate(short, f"{f}:Inverse")


def test_the_scenario_schema_names_no_controller():
    from rlvsim.scenario.schema import ALIASES, ScenarioFile

    fields = set(ScenarioFile.model_fields)
    from rlvsim.control.registry import controllers

    assert not fields & set(controllers()), fields & set(controllers())
    assert "daveml_controller" not in fields and ALIASES == {"cafhc": "cafhc"}


def test_a_duration_override_is_validated_again(short):
    with pytest.raises(InputError, match="simulation.duration"):
        short.with_duration(0.0105)  # not a whole multiple of the output interval
    assert short.with_duration(1.0).spec.simulation.duration == 1.0


@pytest.mark.slow
def test_a_campaign_of_the_daveml_autopilot_flies_what_rlvsim_run_flies():
    """Every hook honoured in a campaign: the autopilot's own 200 Hz, its trimmed start;
    the campaign's run and ``rlvsim run``'s are the same flight, to rounding (two
    programs, batched and single, in which XLA:CPU may fuse different multiply-adds)."""
    from rlvsim.campaign.kernel import CampaignKernel

    c = campaign_from_dict(
        {
            "campaign": {
                "name": "f16",
                "scenario": "nesc_case_13p1",
                "controllers": ["daveml"],
                "runs": 1,
                "seed": 1,
                "chunk_size": 1,
                "duration": {"value": 1.0, "unit": "s"},
            },
            "output": {"metrics_start": {"value": 0.5, "unit": "s"}},
            "dispersion": [
                {
                    "target": "atmosphere.density_scale",
                    "mode": "offset",
                    "distribution": "uniform",
                    "low": -0.1,
                    "high": 0.1,
                    "unit": "1",
                }
            ],
        },
        source="f16 campaign",
    )
    kernel = CampaignKernel(c, "daveml")
    assert kernel.spec.dt_sample == pytest.approx(1.0 / 200.0)
    out = kernel(np.zeros((1, 1)), np.array([0]), 1)
    loop = prepare(load_scenario("nesc_case_13p1").with_duration(1.0), "daveml")
    rec = run(loop)
    deflection, pitch = np.asarray(rec.outputs.deflection), np.asarray(rec.outputs.pitch)
    np.testing.assert_allclose(out["deflection"][0], deflection, rtol=0, atol=1e-13 * np.max(np.abs(deflection)))
    np.testing.assert_allclose(out["attitude"][0][:, 1], pitch, rtol=0, atol=1e-13 * np.max(np.abs(pitch)))
    assert int(out["status"][0]) == 0 and np.isnan(out["metrics"]["max_abs_error_deg"]).all()
    pitch0 = dict(loop.meta.attrs)["trim_pitch_deg"]
    assert np.degrees(float(rec.outputs.pitch[0])) == pytest.approx(pitch0, abs=1e-9)  # the trimmed start


def test_a_missing_section_names_the_keys_without_default():
    from rlvsim.control.cafhc import CafhcSection
    from rlvsim.sim.prepare import _missing_keys

    required = _missing_keys(CafhcSection)
    assert required  # CAFHC's blend radii have no default
    sc = load_scenario("rlv_doublet")  # no [controllers.*]
    with pytest.raises(InputError) as info:
        prepare(sc, "cafhc")
    text = str(info.value)
    assert all(k in text for k in required) and "--controller-params" in text and "[controllers.cafhc]" in text

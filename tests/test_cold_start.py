"""What a first call in a new process does not do (docs/benchmarks.md, "Cold start"): it
does not import xarray or scipy.special before the run is dispatched, and it evaluates
the plant for the design context's first measurement only for a law that reads it. The
run cache, which skips tracing, is tests/test_run_cache.py."""

import subprocess
import sys
import textwrap

import pytest

from rlvsim.scenario import load_scenario
from rlvsim.sim import prepare as prepare_module
from rlvsim.sim.prepare import design_context, prepare


@pytest.fixture(scope="module")
def short():
    return load_scenario("case2").with_duration(0.02)


def test_the_first_measurement_is_evaluated_on_first_use(short):
    ctx = design_context(short, 1e-3)
    assert "measurement" not in vars(ctx)
    pitch = float(ctx.measurement.pitch)
    assert "measurement" in vars(ctx)  # once: cached
    assert pitch == pytest.approx(float(short.initial_conditions().pitch), abs=1e-12)


def test_a_law_that_does_not_read_it_is_built_without_it(short, monkeypatch):
    def refused(*args):
        raise AssertionError("the first measurement was evaluated")

    monkeypatch.setattr(prepare_module, "_measure", refused)
    prepare(short, "cafhc")  # CAFHC's set-up reads the vehicle, the sets and the period
    with pytest.raises(AssertionError, match="first measurement"):
        prepare(short, "lqr")  # LQR linearises the attitude model at the first measurement


def test_a_run_is_dispatched_before_xarray_or_scipy_special_is_imported():
    """The modules a run needs import neither: xarray (0.8 s with its first variable) is
    imported by the result while the run computes, scipy.special only by the DAVE-ML
    uncertainty draws."""
    code = textwrap.dedent(
        """
        import sys
        import rlvsim.sim.run, rlvsim.sim.closed_loop, rlvsim.scenario
        print(sorted(m for m in ("xarray", "pandas", "scipy.special") if m in sys.modules))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"

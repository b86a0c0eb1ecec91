"""Shared fixtures: compiled runs are cached per session (JIT dominates test time)."""

import os
import shutil
import tempfile

import jax

jax.config.update("jax_enable_x64", True)

import functools  # noqa: E402

import pytest  # noqa: E402

#: set by the run's first process for all of its processes (xdist workers, Dask workers, subprocesses)
_RUN_CACHE = "RLVSIM_TEST_RUN_CACHE"


def pytest_addoption(parser):
    parser.addoption(
        "--run-benchmarks",
        action="store_true",
        help="also run the tests marked `benchmark` (the benchmark harness at its smoke size, minutes)",
    )


def pytest_configure(config):
    """One persistent compilation cache for the whole run: a closed loop compiled by one
    test file (or xdist worker, or campaign worker) is loaded from disk by the next instead
    of compiled again (files release their programs when done, ``_release_compiled_programs``).
    ``$RLVSIM_CACHE_DIR`` where it is set (a warm cache across runs); otherwise a new
    directory for this run, removed at its end, so that every run compiles what it needs once,
    as CI does."""
    from rlvsim._cache import enable_compilation_cache

    if not hasattr(config, "workerinput") and "RLVSIM_CACHE_DIR" not in os.environ:
        os.environ["RLVSIM_CACHE_DIR"] = os.environ[_RUN_CACHE] = tempfile.mkdtemp(prefix="rlvsim-test-jax-")
    # compiled runs are not kept whole (sim.executables): tests patch functions of the
    # loop, which changes a run's trace but not its key; tests/test_run_cache.py turns it on
    enable_compilation_cache(runs=False)


def pytest_unconfigure(config):
    if not hasattr(config, "workerinput") and os.environ.get(_RUN_CACHE):
        shutil.rmtree(os.environ.pop(_RUN_CACHE), ignore_errors=True)


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_programs():
    """Free each test file's compiled programs when the file is done.

    A test process that holds every program it has compiled (hundreds of closed loops,
    trims and campaign kernels) grows by gigabytes, and XLA:CPU has crashed compiling in
    such a process (CI, ``test_vehicle_tables.py`` at 95 %). Programs shared within a file
    stay shared; results cached below (NESC frames, trim points) are kept.
    """
    yield
    jax.clear_caches()
    from rlvsim.sim import executables

    executables.clear()


@functools.cache
def nesc_case_frame(case: int):
    from rlvsim.verify.nesc import run_case

    return run_case(case)


@pytest.fixture(scope="session")
def nesc_frames():
    return nesc_case_frame


@functools.cache
def f16_trim_point(case: str, mode: str = "longitudinal"):
    from rlvsim.sim.trim import trim

    return trim(f"nesc_case_{case}", mode=mode)


@pytest.fixture(scope="session")
def f16_trim():
    """The general trim (``rlvsim.trim``) of the F-16 at an NESC case's start, shared."""
    return f16_trim_point


#: test files whose runs take long (closed loops, campaigns on Dask, the benchmark harness):
#: ``pytest -m "not slow"`` leaves them out for a quick loop; CI runs everything.
SLOW_FILES = {
    "test_benchmarks.py",
    "test_campaign.py",
    "test_campaign_store.py",
    "test_nesc_f16.py",
    "test_nesc_verification.py",
    "test_mechanisms.py",
    "test_paper_cases.py",
    "test_baselines.py",
    "test_trim.py",
    "test_trim_f16.py",
    "test_cli.py",
    "test_hl20_flight.py",
    "test_campaign_daveml.py",
}


def pytest_collection_modifyitems(config, items):
    benchmark = pytest.mark.skip(reason="a benchmark, not a test: run with --run-benchmarks")
    for item in items:
        if item.path.name in SLOW_FILES or item.get_closest_marker("verification") is not None:
            item.add_marker(pytest.mark.slow)
        if item.get_closest_marker("benchmark") is not None and not config.getoption("--run-benchmarks"):
            item.add_marker(benchmark)


@pytest.fixture
def wide_console(monkeypatch):
    """The command's tables at 250 columns, whatever the terminal (or none, as under
    pytest-xdist): its console is made when ``rlvsim.cli`` is imported."""
    from rich.console import Console

    from rlvsim import cli

    monkeypatch.setattr(cli, "console", Console(width=250))

"""``benchmarks.struct_of_arrays``: its three forms of one toy right-hand side fly the same
numbers, so that their timings compare like with like (observed: 1.7e-17 of the state's
scale after 500 steps at batch 1024; asserted 1e-13 after 20 steps: a moment's gyroscopic
term left out of the component form fails it), and the toy moves every component of its state by more
than 1e-9 within 20 steps."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from benchmarks import struct_of_arrays as soa  # noqa: E402


def test_the_three_forms_fly_the_same_numbers():
    r = soa.measure(batch=4, steps=20, rounds=1)
    assert set(r) == {"vectors", "components", "components, batch-minor carry"}
    assert r["vectors"]["difference_of_scale"] == 0.0
    for name in ("components", "components, batch-minor carry"):
        assert r[name]["difference_of_scale"] < 1e-13, name
        assert r[name]["ns_per_run_step"] > 0 and r[name]["speedup"] > 0


def test_the_toy_moves_its_state_in_every_component():
    x0 = soa.initial_states(4)
    x = np.asarray(jax.jit(soa.programs(20)["vectors"])(jax.numpy.asarray(x0)))
    assert np.all(np.abs(x - x0) > 1e-9)

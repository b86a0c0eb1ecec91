"""Regression guard for the loop's size: the compiled program of the paper's case with CAFHC
holds one traced copy of a sample (rolled loops: the size does not grow with the run), so
its count of StableHLO operations, with every call expanded as XLA inlines it, is the
per-sample program that XLA compiles and runs.
The reverse-mode gradient of a run is guarded alike (``GRADIENT_BASELINE``).
A rise of more than 10 % fails; a change that adds operations on purpose raises the
baseline with it, and says why in its commit."""

from __future__ import annotations

import re

import pytest

from rlvsim._pytree import replace
from rlvsim.scenario import load_scenario
from rlvsim.sim.closed_loop import _run_compiled
from rlvsim.sim.prepare import prepare

#: StableHLO operations, calls expanded, of the whole case-1 CAFHC run and of case 2 with
#: PID (jax 0.10.2: ``linalg3``'s cross product and adjugate as products of cyclic
#: shifts; 8,678 and 4,170 with them written component by component, commit 9d1e23b, the
#: interval and RK4's stages as loops). For scale: RK4 written out again gave 12,633 and
#: 8,125; commit 90df4c6 gave 20,733 and 13,726.
BASELINE = {("case1", "cafhc"): 6946, ("case2", "pid"): 3954}


def inlined_ops(text: str) -> int:
    """StableHLO operations of a lowered module's ``main`` with every call expanded (XLA
    inlines them: a function called four times is compiled four times)."""
    own: dict[str, int] = {}
    calls: dict[str, list[str]] = {}
    name = None
    for line in text.splitlines():
        m = re.match(r"\s*func\.func (?:public |private )?@([\w.$-]+)", line)
        if m:
            name = m[1]
            own[name], calls[name] = 0, []
            continue
        if name is None:
            continue
        own[name] += len(re.findall(r"(?:=|^)\s*stablehlo\.[a-z_]+\b", line))
        calls[name] += re.findall(r"\bcall @([\w.$-]+)", line)
    memo: dict[str, int] = {}

    def total(f: str) -> int:
        if f not in memo:
            memo[f] = own[f] + sum(total(g) for g in calls[f])
        return memo[f]

    return total("main")


def stablehlo_ops(scenario: str, controller: str, duration: float = 0.1) -> int:
    loop = replace(prepare(load_scenario(scenario).with_duration(duration), controller), meta=None)
    return inlined_ops(_run_compiled.lower(loop).as_text())


@pytest.mark.parametrize(("scenario", "controller"), list(BASELINE))
def test_the_loops_program_does_not_grow(scenario, controller):
    n = stablehlo_ops(scenario, controller)
    assert n <= 1.10 * BASELINE[scenario, controller], (
        f"{n} StableHLO operations, baseline {BASELINE[scenario, controller]}"
    )
    # and it does not depend on the run's length: the sample is traced once
    assert abs(stablehlo_ops(scenario, controller, 0.5) - n) <= 0.01 * n


#: the same count for the reverse-mode gradient (``jax.grad``, the loop checkpointed) of the
#: tracking error's sum of squares over a 0.1-s case-2 run, with respect to every number of
#: the controller's parameters (the plant's evaluations and the controller's step under
#: ``jax.checkpoint``, ``linalg3.regularised_solve``'s derivative written out, the cross
#: product by cyclic shifts; 10,459 and 25,729 at commit a1caafb, before the last two;
#: without the checkpoints, 11,748 and 28,705)
GRADIENT_BASELINE = {"pid": 9733, "cafhc": 19363}


@pytest.mark.parametrize("controller", list(GRADIENT_BASELINE))
def test_the_gradients_program_does_not_grow(controller):
    import jax
    import jax.numpy as jnp

    from rlvsim.sim.closed_loop import run

    loop = replace(prepare(load_scenario("case2").with_duration(0.1), controller, checkpoint=True), meta=None)

    def cost(cparams):
        return jnp.sum(run(replace(loop, cparams=cparams)).info["error"] ** 2)

    n = inlined_ops(jax.jit(jax.grad(cost)).lower(loop.cparams).as_text())
    assert n <= 1.10 * GRADIENT_BASELINE[controller], (
        f"{n} StableHLO operations, baseline {GRADIENT_BASELINE[controller]}"
    )


def test_importing_the_package_compiles_nothing():
    """Importing rlvsim and everything a scenario needs (the schema imports every non-ideal
    component) runs no XLA compilation: a JAX operation at a module's top level would be
    compiled in every process that imports it (the gyro's mask was 7 compilations, 0.19 s
    without a cache). Checked in a fresh process, JAX's own compile events counted."""
    import subprocess
    import sys

    code = (
        "import jax.monitoring\n"
        "n = []\n"
        "compiled = '/jax/core/compile/backend_compile_duration'\n"
        "jax.monitoring.register_event_duration_secs_listener(\n"
        "    lambda name, secs, **kw: n.append(name) if name == compiled else None)\n"
        "import rlvsim, rlvsim.scenario, rlvsim.sim.run, rlvsim.realism.gyro, rlvsim.campaign.spec\n"
        "print(len(n))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "0", f"compilations at import: {out.stdout.split()[-1]}"

"""rlvsim: attitude control of reusable launch vehicles during atmospheric reentry.

A verified rigid-body 6-DoF simulator in JAX (float64), the compound adaptive fuzzy
H-infinity controller (CAFHC) of Mao, Dou, Zong & Ding and its AFHC baseline, and
Monte Carlo campaigns. SI units and radians inside; degrees only at the edges.
"""

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"


def simulate(scenario, controller: str = "cafhc"):
    """Fly a scenario (a path, a shipped name or a loaded ``Scenario``) with a controller
    (``cafhc``, ``afhc``, ``none``); returns a ``SimulationResult``."""
    from rlvsim.sim.run import simulate as _simulate

    return _simulate(scenario, controller)


def trim(scenario, **options):
    """Trim a scenario (``rlvsim.sim.trim.trim``): returns a ``TrimPoint``."""
    from rlvsim.sim.trim import trim as _trim

    return _trim(scenario, **options)


def linearize(scenario, at=None, **trim_options):
    """Linearise a scenario about a trim point (``rlvsim.sim.linearize.linearize``): returns a
    ``LinearModel`` (``.sys`` a ``control.StateSpace``, ``.modes``, ``.modes_table()``)."""
    from rlvsim.sim.linearize import linearize as _linearize

    return _linearize(scenario, at=at, **trim_options)

"""Gain tuning through the closed loop (docs/tuning.md): tunable parameters, costs from the
standard metrics, and the methods that minimise them."""

from rlvsim.tune.costs import TERMS, CostWeights
from rlvsim.tune.problem import TuningProblem

__all__ = ["TERMS", "CostWeights", "TuningProblem"]

"""Why a run ended: ``Status`` and the bounds of a valid state.

They are defined with the plant (``rlvsim.dynamics.validity``), which classifies its own
states; the simulation reports them. Re-exported here, where runs and stores use them.
"""

from rlvsim.dynamics.validity import MAX_BODY_RATE_RAD_S, MAX_SPEED_M_S, Status  # noqa: F401

__all__ = ["MAX_BODY_RATE_RAD_S", "MAX_SPEED_M_S", "Status"]

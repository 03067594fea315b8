"""Layer 4: plants (the hydraulic simulator, the CAN driver) behind one interface."""

from breaker.plants.loop import LoopResult, NeutralController, StopReason, run_loop
from breaker.plants.pacing import Pacer
from breaker.plants.plant import Plant

__all__ = ["LoopResult", "NeutralController", "Pacer", "Plant", "StopReason", "run_loop"]

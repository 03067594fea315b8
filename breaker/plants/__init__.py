"""Layer 4: plants (the hydraulic simulator, the CAN driver) behind one interface."""

from breaker.plants.loop import LoopRecord, run_loop
from breaker.plants.plant import Plant

__all__ = ["LoopRecord", "Plant", "run_loop"]

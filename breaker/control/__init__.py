"""Layer 3: force estimation, impedance, actuator control, trajectories, the sequence."""

from breaker.control.controller import Controller

__all__ = ["Controller"]

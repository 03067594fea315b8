"""The phases of the rock-breaking sequence, each declaring what kind of phase it is.

A phase's traits are declared here, on the member itself, and nowhere else: whether the tool
moves freely along a Cartesian reference (tracking error is watched, the run report's dynamic
error), whether the boom is idle in it (not ``busy``), whether the valves get a neutral command.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


@dataclass(frozen=True)
class PhaseTraits:
    """What kind of phase a :class:`Phase` is.

    Attributes:
        free_motion: The tool moves freely along a Cartesian reference.
        idle: The boom stays where it is until the operator asks for something.
        neutral: The valves are commanded neutral (nothing is controlled).
    """

    free_motion: bool = False
    idle: bool = False
    neutral: bool = False


_FREE = PhaseTraits(free_motion=True)
_PLAIN = PhaseTraits()


class Phase(StrEnum):
    """The states of the sequence; the value is the phase's name in logs and on the page."""

    traits: PhaseTraits

    def __new__(cls, value: str, traits: PhaseTraits = _PLAIN) -> Phase:
        member = str.__new__(cls, value)
        member._value_ = value
        member.traits = traits
        return member

    REST = "rest", PhaseTraits(idle=True, neutral=True)
    UNFOLD = "unfold"
    STANDBY = "standby", PhaseTraits(idle=True)
    MOVE = "move_above", _FREE
    SETTLE = "settle", _FREE
    APPROACH = "approach", _FREE
    HAMMER = "hammering"
    STOP = "stop"
    RETRACT = "retract", _FREE
    RETURN = "return", _FREE
    FOLD = "fold"
    HOLD = "hold", PhaseTraits(idle=True, neutral=True)

    @property
    def free_motion(self) -> bool:
        """The tool moves freely along a Cartesian reference (its tracking error is watched)."""
        return self.traits.free_motion

    @property
    def idle(self) -> bool:
        """The boom stays where it is until the operator asks for something."""
        return self.traits.idle

    @property
    def neutral(self) -> bool:
        """The valves are commanded neutral in this phase."""
        return self.traits.neutral


#: Phases in which the tool moves freely along a Cartesian reference.
FREE_MOTION: tuple[Phase, ...] = tuple(p for p in Phase if p.free_motion)

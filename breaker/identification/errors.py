"""Exceptions of the identification package."""

from __future__ import annotations

from breaker.errors import BreakerError


class IdentificationError(BreakerError):
    """Identification cannot proceed: bad options, too little data, a log it must refuse.

    Attributes:
        what: The item at fault, e.g. ``"log"`` or ``"option 'cutoff_hz'"``.
        reason: What is wrong and what is allowed.
    """

    def __init__(self, what: str, reason: str):
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")

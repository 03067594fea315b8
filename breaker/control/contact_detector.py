"""Contact detection on the estimated force, with hysteresis."""

from __future__ import annotations

from breaker.errors import InvalidParameter


class ContactDetector:
    """Contact is declared when the force exceeds ``on_threshold`` for ``on_samples`` samples and
    released when it falls below ``off_threshold`` for ``off_samples`` samples.

    Args:
        on_threshold: Force that declares contact (N), positive.
        off_threshold: Force that releases contact (N), below ``on_threshold``.
        on_samples: Consecutive samples above ``on_threshold`` needed.
        off_samples: Consecutive samples below ``off_threshold`` needed.
    """

    def __init__(self, on_threshold: float, off_threshold: float, on_samples: int = 2, off_samples: int = 3):
        if not on_threshold > 0.0:
            raise InvalidParameter("on_threshold", on_threshold, "positive (N)")
        if not 0.0 <= off_threshold < on_threshold:
            raise InvalidParameter("off_threshold", off_threshold, f"in [0, on_threshold={on_threshold:g}) N")
        if on_samples < 1 or off_samples < 1:
            raise InvalidParameter("on_samples/off_samples", (on_samples, off_samples), "at least 1")
        self.on_threshold = float(on_threshold)
        self.off_threshold = float(off_threshold)
        self.on_samples = int(on_samples)
        self.off_samples = int(off_samples)
        self.in_contact = False
        self._count = 0

    def set_thresholds(self, on_threshold: float, off_threshold: float) -> None:
        """New declaring and releasing thresholds (N), checked as at construction; the state stays.

        Raises:
            InvalidParameter: ``on_threshold`` not positive or ``off_threshold`` not in [0, on).
        """
        if not on_threshold > 0.0:
            raise InvalidParameter("on_threshold", on_threshold, "positive (N)")
        if not 0.0 <= off_threshold < on_threshold:
            raise InvalidParameter("off_threshold", off_threshold, f"in [0, on_threshold={on_threshold:g}) N")
        self.on_threshold = float(on_threshold)
        self.off_threshold = float(off_threshold)

    def reset(self) -> None:
        """Back to no contact."""
        self.in_contact = False
        self._count = 0

    def update(self, force: float) -> bool:
        """Feed one force sample (N, positive pressing); returns whether in contact."""
        if not self.in_contact:
            self._count = self._count + 1 if force > self.on_threshold else 0
            if self._count >= self.on_samples:
                self.in_contact = True
                self._count = 0
        else:
            self._count = self._count + 1 if force < self.off_threshold else 0
            if self._count >= self.off_samples:
                self.in_contact = False
                self._count = 0
        return self.in_contact

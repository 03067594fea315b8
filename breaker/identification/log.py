"""A recorded experiment: what crossed the plant boundary, sample by sample, as arrays.

The identification reads :class:`ExperimentLog` only, whatever recorded it: the simulator or
the CAN driver through :mod:`breaker.identification.experiment`, or a file written by
:meth:`ExperimentLog.save` (NumPy ``.npz``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breaker.errors import IdentificationError
from breaker.signals import SensorSample


def _frozen(values: object, dtype: type = float) -> np.ndarray:
    out: np.ndarray = np.array(values, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class ExperimentLog:
    """Sensor samples of one experiment as arrays.

    Attributes:
        time: Sample times (s), shape (N,).
        q: Joint angles (rad), shape (N, n).
        p1: Piston-side pressures (Pa), shape (N, m).
        p2: Rod-side pressures (Pa), shape (N, m).
        fault: The plant fault reported with each sample ("" while healthy), shape (N,).
        hammer_on: Whether the hammer ran, shape (N,).
        boom: Name of the boom that produced it, if known.
    """

    time: np.ndarray
    q: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    fault: np.ndarray
    hammer_on: np.ndarray
    boom: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", _frozen(self.time))
        object.__setattr__(self, "q", _frozen(np.atleast_2d(self.q)))
        object.__setattr__(self, "p1", _frozen(np.atleast_2d(self.p1)))
        object.__setattr__(self, "p2", _frozen(np.atleast_2d(self.p2)))
        object.__setattr__(self, "fault", _frozen(self.fault, str))
        object.__setattr__(self, "hammer_on", _frozen(self.hammer_on, bool))
        n = self.time.shape[0]
        if self.time.ndim != 1:
            raise IdentificationError("log 'time'", f"must be one-dimensional, got shape {self.time.shape}")
        for name in ("q", "p1", "p2", "fault", "hammer_on"):
            arr = getattr(self, name)
            if arr.shape[0] != n:
                raise IdentificationError(
                    f"log '{name}'", f"has {arr.shape[0]} samples, 'time' has {n}"
                )
        if self.p1.shape != self.p2.shape:
            raise IdentificationError("log 'p2'", f"shape {self.p2.shape} differs from p1 {self.p1.shape}")

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @classmethod
    def from_samples(cls, samples: Sequence[SensorSample], boom: str = "") -> ExperimentLog:
        """Collect plant samples (e.g. ``run_loop(...).samples``).

        Raises:
            IdentificationError: ``samples`` is empty.
        """
        if not samples:
            raise IdentificationError("log", "has no samples")
        return cls(
            np.array([s.time for s in samples]),
            np.array([s.q for s in samples]),
            np.array([s.p1 for s in samples]),
            np.array([s.p2 for s in samples]),
            np.array([s.fault or "" for s in samples], dtype=str),
            np.array([s.hammer_on for s in samples], dtype=bool),
            boom,
        )

    def check_boom(self, n_joints: int, n_actuators: int) -> None:
        """Raise unless the log has ``n_joints`` angles and ``n_actuators`` pressure pairs.

        Raises:
            IdentificationError: The shapes do not match the boom.
        """
        if self.q.shape[1] != n_joints or self.p1.shape[1] != n_actuators:
            raise IdentificationError(
                "log",
                f"has {self.q.shape[1]} joint angles and {self.p1.shape[1]} pressure pairs; the boom "
                f"has {n_joints} joints and {n_actuators} actuators",
            )

    def save(self, path: str | Path) -> None:
        """Write the log as a NumPy ``.npz`` file."""
        np.savez_compressed(
            Path(path),
            time=self.time,
            q=self.q,
            p1=self.p1,
            p2=self.p2,
            fault=self.fault,
            hammer_on=self.hammer_on,
            boom=np.array(self.boom),
        )

    @classmethod
    def load(cls, path: str | Path) -> ExperimentLog:
        """Read a log written by :meth:`save`.

        Raises:
            IdentificationError: The file is missing, not an ``.npz`` or lacks a field.
        """
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                fields = {k: data[k] for k in data.files}
        except (OSError, ValueError) as err:
            raise IdentificationError(f"log {str(path)!r}", f"cannot be read as .npz: {err}") from err
        missing = [k for k in ("time", "q", "p1", "p2") if k not in fields]
        if missing:
            raise IdentificationError(f"log {str(path)!r}", f"lacks the arrays {missing}")
        n = fields["time"].shape[0]
        return cls(
            fields["time"],
            fields["q"],
            fields["p1"],
            fields["p2"],
            fields.get("fault", np.full(n, "")),
            fields.get("hammer_on", np.zeros(n, bool)),
            str(fields.get("boom", np.array(""))),
        )

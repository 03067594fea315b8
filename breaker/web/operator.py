"""The rock-breaking sequence as the operator session's backend, and a simulated machine.

:class:`SequenceOperator` puts a :class:`~breaker.control.sequence.BreakingSequence` behind the
same :class:`~breaker.control.sequence.Operator` protocol, for the operator session: commands
and state pass through, a finished target becomes a report (the controller's own view, plus the
simulator's ground truth when the plant is one), and the page gets rocks and paths to draw.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from breaker.control.sequence import BreakingSequence, CycleLog, Operator, Phase, TargetResult
from breaker.errors import BreakerError, UnreachableTarget
from breaker.kinematics.site_poses import resolve_poses
from breaker.model import Boom, Site
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs import RunRecord, build_report
from breaker.runs.scenario import default_rock
from breaker.signals import Command, SensorSample

#: Length of the recent tool trace and references drawn in the preview (cycles).
TRACE_CYCLES = 3000


class SequenceOperator:
    """A :class:`BreakingSequence` as the operator session's :class:`~breaker.control.sequence.Operator`.

    With a simulator, each cycle's ground truth is recorded from the start of a target, and a
    finished target gets the same report as ``breaker run`` (:func:`breaker.runs.build_report`);
    on a real machine the report is the controller's own :class:`TargetResult`.

    Args:
        sequence: The sequence (its ``record`` must be on for the drawn paths and the report).
        sim: The simulator it drives, if it is one (ground truth for the report and the rocks).
        rock_of: Index of the simulator's rock on each cell.
    """

    def __init__(
        self,
        sequence: BreakingSequence,
        sim: Simulator | None = None,
        rock_of: Mapping[int, int] | None = None,
    ):
        self.sequence = sequence
        self.sim = sim
        self.rock_of = dict(rock_of or {})
        self._report: dict[str, Any] | None = None
        self._reported: object = None
        self._reach: dict[int, str | None] | None = None
        self._rows: list[tuple[float, np.ndarray, np.ndarray, float, bool, bool]] = []
        self._base: tuple[int, float] = (0, 0.0)

    # ------------------------------------------------------------------ controller
    def step(self, sample: SensorSample) -> Command:
        """One cycle of the sequence; a finished target becomes the report."""
        seq = self.sequence
        if self.sim is not None and seq.target is not None:
            t = self.sim.truth
            k = self.rock_of.get(seq.target)
            contact = bool(k is not None and t.rocks[k].in_contact)
            self._rows.append((t.time, t.q, t.tool_position, float(t.tool_force[2]), contact, t.hammer_on))
        command = seq.step(sample)
        result = seq.result
        if (
            result is not None
            and result is not self._reported
            and result.outcome is not None
            and (result.standby_at is not None or result.outcome in ("stopped", "fault"))
        ):
            self._reported = result
            self._report = self._build_report(result)
        return command

    def _build_report(self, result: TargetResult) -> dict[str, Any]:
        own: dict[str, Any] = {"completed": result.outcome == "broken" and result.standby_at is not None}
        own.update(dataclasses.asdict(result))
        if self.sim is None or not self._rows or result.target not in self.rock_of:
            return own
        final = self.sim.truth
        impacts0, blank0 = self._base
        final = dataclasses.replace(
            final,
            rocks=(final.rocks[self.rock_of[result.target]],),
            grid_impacts=final.grid_impacts - impacts0,
            blank_firing_time=final.blank_firing_time - blank0,
        )
        time_, q, tool, fz, contact, hammer = (np.array(col) for col in zip(*self._rows, strict=True))
        record = RunRecord(
            self.sequence.boom, self.sequence.site, result.target, self.sequence, time_, q, tool, fz,
            contact.astype(bool), hammer.astype(bool), final, final.rocks[0].first_contact_time,
        )
        try:
            report = build_report(record)
        except (ValueError, IndexError, BreakerError) as err:  # a stopped run may lack phases
            own["report_error"] = str(err)
            return own
        report.setdefault("outcome", result.outcome)
        report.setdefault("reason", result.reason)
        return dict(report)

    # ------------------------------------------------------------------ operator requests
    def start(self, cell: int) -> None:
        """Serve a cell (the boom unfolds first from rest).

        Raises:
            BreakerError: The sequence refuses (unreachable, in the safe hold, ...).
        """
        seq = self.sequence
        idle = not seq.busy
        seq.start(cell)
        if idle:  # a new run: its report covers this target only
            seq.log = CycleLog()
            self._rows = []
            if self.sim is not None:
                t = self.sim.truth
                self._base = (t.grid_impacts, t.blank_firing_time)

    def stop(self, reason: str = "operator stop") -> None:
        """Safe hold at the next cycle."""
        self.sequence.stop(reason)

    def resume(self) -> None:
        """Leave the safe hold: back to standby."""
        self.sequence.resume()

    def return_to_rest(self) -> None:
        """Fold to rest (leaves the safe hold)."""
        self.sequence.return_to_rest()

    # ------------------------------------------------------------------ state
    @property
    def phase(self) -> Phase:
        """The sequence's phase."""
        return self.sequence.phase

    @property
    def hammer_on(self) -> bool:
        """Whether the sequence commands the hammer on."""
        return self.sequence.hammer_on

    @property
    def faults(self) -> Sequence[str]:
        """The sequence's faults, in order."""
        return self.sequence.faults

    @property
    def events(self) -> Sequence[tuple[float, str]]:
        """The sequence's events, in order: (time (s), words)."""
        return self.sequence.events

    @property
    def result(self) -> TargetResult | None:
        """The controller's own record of the current or last target."""
        return self.sequence.result

    @property
    def target(self) -> int | None:
        """The cell being served."""
        return self.sequence.target

    @property
    def busy(self) -> bool:
        """Whether the boom works on its own (serving a target, returning or folding)."""
        return bool(self.sequence.busy)

    @property
    def force_estimate(self) -> np.ndarray:
        """Estimated force of the rock on the tool (N, base frame), shape (3,)."""
        return self.sequence.force_estimate

    @property
    def report(self) -> Mapping[str, Any] | None:
        """The last finished target's report."""
        return self._report

    def reachability(self) -> Mapping[int, str | None]:
        """Per cell: None if the whole sequence can serve it, else why not (computed once)."""
        if self._reach is None:
            reach: dict[int, str | None] = {}
            for n in self.sequence.site.cell_numbers():
                try:
                    self.sequence.plan_target(n)
                except UnreachableTarget as err:
                    reach[n] = str(err.reason) if getattr(err, "reason", None) else str(err)
                except BreakerError as err:
                    reach[n] = str(err)
                else:
                    reach[n] = None
            self._reach = reach
        return self._reach

    def rocks(self) -> list[tuple[np.ndarray, float]]:
        """The simulator's unbroken rocks to draw: (centre (m), radius (m)) each."""
        if self.sim is None:
            return []
        return [
            (np.array([r.rock.x, r.rock.y, r.rock.top_z - r.rock.radius]), r.rock.radius)
            for r in self.sim.truth.rocks
            if not r.broken
        ]

    def planned_path(self) -> np.ndarray | None:
        """The planned tool path for the current target (m, (3, 3)): standby, above the cell,
        the expected rock top (the approach goes down from there until contact)."""
        seq = self.sequence
        if seq.target is None:
            return None
        site = seq.site
        return np.array(
            [seq.standby_x[:3], site.cell_target(seq.target), site.cell_target(seq.target, site.rock_top_z_m)]
        )

    def paths(self) -> dict[str, np.ndarray]:
        """Paths to draw (m, (N, 3)): ``planned``, and the recent ``tool`` trace with the
        ``nominal`` (x0) and ``modified`` (x_ref, impedance) references."""
        out: dict[str, np.ndarray] = {}
        planned = self.planned_path()
        if planned is not None:
            out["planned"] = planned
        lg = self.sequence.log
        k = len(lg.time)
        if k < 2:
            return out
        lo = max(0, k - TRACE_CYCLES)
        step = max(1, (k - lo) // 400)
        sel = slice(lo, k, step)
        out["tool"] = np.array([x[:3] for x in lg.x[sel]])
        out["nominal"] = np.array([x[:3] for x in lg.x0[sel]])
        out["modified"] = np.array([x[:3] for x in lg.x_ref[sel]])
        return out


def simulated_machine(
    boom: Boom,
    site: Site,
    *,
    cells: tuple[int, ...] | None = None,
    seed: int = 0,
    sim_config: SimConfig | None = None,
) -> tuple[Simulator, SequenceOperator]:
    """The simulator with a rock on each given cell (every cell by default), at rest, and the
    sequence in front of it.

    Rocks are those of ``breaker run`` (:func:`breaker.runs.scenario.default_rock`): on the
    cell centre, top at the site's expected rock height.

    Args:
        boom: The boom.
        site: The site.
        cells: Cells that carry a rock; None puts one on every cell.
        seed: Seed of the simulator (noise, break times).
        sim_config: Simulator settings.
    """
    site = resolve_poses(site, boom)  # poses given as tool positions -> joint angles
    numbers = site.cell_numbers() if cells is None else cells
    rocks = [default_rock(site, n) for n in numbers]
    sim = Simulator(boom, sim_config, rocks=rocks, seed=seed, q0=np.array(site.rest_q))
    sequence = BreakingSequence(boom, site)
    return sim, SequenceOperator(sequence, sim, {n: k for k, n in enumerate(numbers)})


if TYPE_CHECKING:  # mypy checks that the web page's backend is an Operator
    _OPERATOR: type[Operator] = SequenceOperator

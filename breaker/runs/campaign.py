"""Monte-Carlo validation campaigns: many closed-loop runs on plants and scenarios drawn from an
uncertainty envelope, on a Dask cluster (an embedded local one, or an existing one).

Each run ``index`` draws, from ``run_rng(seed, index)`` (:mod:`breaker.runs.envelope`), a plant
(a perturbed copy of the controller's URDF, :mod:`breaker.runs.perturb`), sensors (pressure
offsets per sensor, noise, encoder resolution, delay), a rock (top height, position in the cell,
size, strength) and a target cell, then serves the target with the controller on the
*unperturbed* boom and reports (:func:`breaker.runs.report.build_report`). A run that raises is
a row with its error. The table is sorted by run index and written with exact float text, so the
same seed gives the same table bit for bit on any engine.
"""

from __future__ import annotations

import hashlib
import math
import time as _time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from breaker.control.sequence import SequenceConfig
from breaker.model import Boom
from breaker.model.site import Site
from breaker.plants.sim import ConvexRock, Rock, SimConfig
from breaker.runs.envelope import (
    ROCK_UNITS,
    Drawer,
    Envelope,
    base_rng,
    physics_rng,
    rock_geometry,
    run_rng,
    shaped_rock,
)
from breaker.runs.perturb import perturb_real_physics, perturb_urdf
from breaker.runs.report import REPORT_KEYS, TARGET_KEYS, build_report, meets
from breaker.runs.scenario import run_target
from breaker.signals import SensorSample

#: Leading columns of the run table, before the drawn parameters.
HEAD = ("index", "seed", "sim_seed", "target")
#: Trailing columns, after the metrics.
TAIL = ("outcome", "controller_outcome", "meets_targets", "missed", "faults", "error")


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs, picklable for a Dask worker.

    Attributes:
        index: The run's index in the campaign.
        seed: The campaign seed.
        boom_xml: The controller's URDF text.
        site: The site.
        envelope: The uncertainty envelope.
        targets: The cells to draw the target from.
        max_time_s: Simulated time limit of the run (s).
        commission: Commission each drawn plant first (:mod:`breaker.runs.commission`, through
            the run's sensors) and give the controller the calibrated URDF and sensor offsets.
    """

    index: int
    seed: int
    boom_xml: str
    site: Site
    envelope: Envelope
    targets: tuple[int, ...]
    max_time_s: float = 400.0
    commission: bool = False


class SensorModel:
    """Fixed pressure offsets (Pa) and a delay (whole control periods) on the sensor samples.

    The delayed sample keeps the current time stamp: the controller reads old values now.
    """

    def __init__(self, p1_offset: np.ndarray, p2_offset: np.ndarray, delay_cycles: int):
        self.p1_offset = np.asarray(p1_offset, float)
        self.p2_offset = np.asarray(p2_offset, float)
        self.delay_cycles = int(delay_cycles)
        self._queue: deque[SensorSample] = deque()

    def __call__(self, sample: SensorSample) -> SensorSample:
        """The sample the controller sees."""
        self._queue.append(sample)
        old = self._queue[0]  # the first sample is held until the delay has filled
        if len(self._queue) > self.delay_cycles:
            self._queue.popleft()
        return replace(sample, q=old.q, p1=old.p1 + self.p1_offset, p2=old.p2 + self.p2_offset)


@dataclass
class Drawn:
    """One run's draw: the plant's URDF, the simulator settings, sensors, rock, target, seed."""

    plant_xml: str
    sim_config: SimConfig
    sensors: SensorModel
    rock: Rock | ConvexRock
    target: int
    sim_seed: int
    values: dict[str, float]


_BOOMS: dict[str, Boom] = {}


def _controller_boom(xml: str) -> Boom:
    key = hashlib.sha256(xml.encode()).hexdigest()
    if key not in _BOOMS:
        _BOOMS.clear()
        _BOOMS[key] = Boom.from_xml(xml)
    return _BOOMS[key]


def real_plant_xmls(names: Sequence[str], boom: Boom) -> list[str]:
    """The URDF texts of the named plants (``urdf/plants/``) that reconstruct ``boom``.

    A plant reconstructs the boom its ``<breaker:plant model="...">`` names; others are skipped.

    Raises:
        UnknownName: No such plant file.
    """
    from breaker.runs.thesis_experiment import load_plant

    out = []
    for name in names:
        plant = load_plant(name)
        marks = plant.description.extension.get("plant", ())
        if marks and marks[0].get("model") == boom.name:
            out.append(plant.description.xml)
    return out


def draw_run(task: RunTask, boom: Boom) -> Drawn:
    """Draw run ``task.index``: plant, sensors, rock, target and simulator seed, in that order.

    With ``plant.real_plants`` the plant's base (the controller's URDF or one of those plants)
    is drawn first from its own stream; the perturbations then apply around it.
    """
    env, site = task.envelope, task.site
    d = Drawer(env, run_rng(task.seed, task.index))
    base = task.boom_xml
    if env.real_plants:
        bases = [task.boom_xml, *real_plant_xmls(env.real_plants, boom)]
        pick = min(int(float(base_rng(task.seed, task.index).random()) * len(bases)), len(bases) - 1)
        base = bases[pick]
        d.values["plant.base"] = float(pick)  # 0: the controller's URDF, k: the k-th fitting real plant
    # the real-plant physics from a stream of its own (other draws unchanged); not table columns,
    # which are the same for every run: they exist on real-plant bases only (physics_rng redraws them)
    plant_xml = perturb_urdf(perturb_real_physics(base, Drawer(env, physics_rng(task.seed, task.index))), d)
    nominal = SimConfig()
    offsets = {}
    for port in ("p1", "p2"):
        offsets[port] = np.array([
            d.draw("sensors.pressure_offset_pa", f"sensors.{port}_offset_pa.{a.name}", 0.0) for a in boom.actuators
        ])
    noise = d.draw("sensors.pressure_noise_pa", "sensors.pressure_noise_pa", nominal.pressure_noise)
    resolution = d.draw("sensors.encoder_resolution_rad", "sensors.encoder_resolution_rad", nominal.encoder_resolution)
    delay_s = d.draw("sensors.delay_s", "sensors.delay_s", 0.0)
    drawn_offsets = env.range("sensors.pressure_offset_pa") is not None
    sim_config = replace(
        nominal, pressure_noise=noise, encoder_resolution=resolution,
        pressure_offset=0.0 if drawn_offsets else nominal.pressure_offset,
    )
    sensors = SensorModel(offsets["p1"], offsets["p2"], round(delay_s / SequenceConfig().dt))
    # the rock
    u_target = float(d.rng.random())
    target = task.targets[min(int(u_target * len(task.targets)), len(task.targets) - 1)]
    d.values["target"] = float(target)
    x, y = site.cell_center(target)
    top, r, angle, radius = rock_geometry(d, site, task.seed, task.index)
    d.values["rock.dx_m"], d.values["rock.dy_m"] = r * math.cos(angle), r * math.sin(angle)
    default = Rock(x, y, top)
    bt = d.draw("rock.break_time_s", "rock.break_time_s", math.nan)
    stiffness = d.draw("rock.stiffness_n_m", "rock.stiffness_n_m", default.stiffness)
    feed_scale = d.draw("rock.min_feed_force_scale", "rock.min_feed_force_scale", 1.0)
    min_feed = None
    if env.range("rock.min_feed_force_scale") is not None:
        min_feed = feed_scale * boom.hydraulics.hammer.min_feed_force
    disc = Rock(
        x + d.values["rock.dx_m"], y + d.values["rock.dy_m"], top, radius=radius, stiffness=stiffness,
        break_time=default.break_time if math.isnan(bt) else bt, min_feed_force=min_feed,
    )
    cell = (x, y) if env.range(ROCK_UNITS[1][1]) is not None else None  # the physical envelope: over the cell
    rock = shaped_rock(env, task.seed, task.index, disc, site.grid_top_z_m, d.values, cell)  # its own stream
    d.values["truth.reachable"] = float(reachable(rock, x, y, site.floor_z_m))
    sim_seed = int(d.rng.integers(2**31))
    return Drawn(plant_xml, sim_config, sensors, rock, target, sim_seed, d.values)


def reachable(rock: Rock | ConvexRock, x: float, y: float, floor_z: float) -> bool:
    """Whether the drawn rock can be met by the sequence at all (simulator truth, m).

    The sequence descends the vertical through the cell centre ``(x, y)`` down to the site's
    approach floor ``floor_z`` (grid top + floor margin) and no further. The rock is reachable
    when that vertical enters it above the floor: a rock drawn lower, or off-centre so far that
    the vertical passes beside it, has ``no_contact`` as its correct outcome. The tool's radius
    is not counted (a rock touched only by the tool's rim is called unreachable).
    """
    if isinstance(rock, ConvexRock):
        top = rock.top_z + 1.0
        dist = float(rock.ray_cast(np.array([x, y, top]), np.array([0.0, 0.0, -1.0])))
        return math.isfinite(dist) and top - dist > floor_z
    return math.hypot(x - rock.x, y - rock.y) <= rock.radius and rock.top_z > floor_z


def _cell(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_one(task: RunTask) -> dict[str, Any]:
    """Draw and run one campaign run; a run that raises is a row with its error (never raises)."""
    row: dict[str, Any] = {"index": task.index, "seed": task.seed}
    try:
        boom = _controller_boom(task.boom_xml)
        drawn = draw_run(task, boom)
        row.update({"sim_seed": drawn.sim_seed, "target": drawn.target})
        row.update({k: _cell(v) for k, v in drawn.values.items() if k != "target"})
        plant = Boom.from_xml(drawn.plant_xml)
        controller = boom
        sensors: Callable[[SensorSample], SensorSample] = drawn.sensors
        if task.commission:
            controller, sensors = _commissioned(boom, plant, task, drawn)
        record = run_target(
            controller, task.site, drawn.target, seed=drawn.sim_seed, sim_config=drawn.sim_config, rock=drawn.rock,
            max_time_s=task.max_time_s, plant_boom=plant, sensor_filter=sensors,
        )
        report = build_report(record)
    except Exception as err:  # a failed run is data, not the end of the campaign
        row["error"] = f"{type(err).__name__}: {err}".replace("\n", " ")
        row["meets_targets"] = False
        row["completed"] = False
        return row
    for key in REPORT_KEYS:
        row[key] = report[key]
    row["outcome"] = report["outcome"]
    row["controller_outcome"] = report["controller_outcome"]
    row["meets_targets"] = report["meets_targets"]
    row["missed"] = " ".join(k for k in TARGET_KEYS if meets(k, report[k]) is not True)
    row["faults"] = "; ".join(report["faults"])
    row["error"] = ""
    return row


def _commissioned(
    boom: Boom, plant: Boom, task: RunTask, drawn: Drawn
) -> tuple[Boom, Callable[[SensorSample], SensorSample]]:
    """The controller's boom and sensor path after commissioning the drawn plant."""
    from breaker.runs.commission import commission_simulated
    from breaker.runs.commission_report import calibrated_urdf

    s = drawn.sensors
    result = commission_simulated(
        boom, plant, task.site.grid_top_z_m, drawn.sim_config, SensorModel(s.p1_offset, s.p2_offset, s.delay_cycles),
        seed=drawn.sim_seed + 1,
    )
    correction = result.sensor_correction()
    return Boom.from_xml(calibrated_urdf(result)), lambda sample: correction(s(sample))


def columns_for(task: RunTask) -> list[str]:
    """The run table's columns (the same for every run of a campaign)."""
    boom = _controller_boom(task.boom_xml)
    drawn = draw_run(task, boom)
    params = [k for k in drawn.values if k != "target"]
    return [*HEAD, *params, *REPORT_KEYS, *TAIL]


@dataclass
class CampaignResult:
    """The rows finished (sorted by index), whether the campaign was interrupted, and timing."""

    rows: list[dict[str, Any]]
    interrupted: bool
    wall_s: float
    engine: str


def run_campaign(
    tasks: Sequence[Any],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    on_row: Callable[[list[dict[str, Any]]], None] | None = None,
    runner: Callable[[Any], dict[str, Any]] | None = None,
) -> CampaignResult:
    """Run the tasks on a Dask cluster (or serially with ``workers=0`` and no scheduler).

    Args:
        tasks: The runs.
        scheduler: Address of an existing Dask scheduler (``tcp://host:port``); None starts an
            embedded local cluster bound to 127.0.0.1.
        workers: Worker processes of the local cluster (one per core by default); 0 runs
            serially in this process.
        progress: Show a progress bar over runs.
        on_row: Called with the rows so far after each finished run (for checkpoints).
        runner: Runs one task into its row (a picklable module-level function); :func:`run_one`
            by default (the autopilot's campaigns give theirs).

    Ctrl-C stops the campaign: the runs finished so far are returned with ``interrupted``.
    """
    from tqdm import tqdm

    t0 = _time.perf_counter()
    rows: list[dict[str, Any]] = []
    bar = tqdm(total=len(tasks), unit="run", desc="campaign", disable=not progress)
    interrupted = False

    def add(row: dict[str, Any]) -> None:
        rows.append(row)
        bar.update(1)
        if on_row is not None:
            on_row(rows)

    import os

    serial = scheduler is None and workers == 0
    n = workers if workers is not None else (os.cpu_count() or 1)
    engine = "serial" if serial else f"scheduler {scheduler}" if scheduler is not None else f"local ({n} workers)"
    try:
        if serial:
            for task in tasks:
                add((runner or run_one)(task))
        else:
            _run_dask(tasks, scheduler, n, add, runner or run_one)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    rows.sort(key=lambda r: int(r["index"]))
    return CampaignResult(rows, interrupted, _time.perf_counter() - t0, engine)


def _run_dask(
    tasks: Sequence[Any], scheduler: str | None, workers: int, add: Callable[[dict[str, Any]], None],
    runner: Callable[[Any], dict[str, Any]],
) -> None:
    import importlib
    import logging
    import signal
    import threading

    dd: Any = importlib.import_module("distributed")  # untyped: used through Any
    Client, LocalCluster, as_completed = dd.Client, dd.LocalCluster, dd.as_completed

    cluster = None
    if scheduler is None:
        # the worker processes start with SIGINT ignored (inherited): Ctrl-C reaches this
        # process only, which stops the campaign and closes the cluster
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                # CRITICAL: a worker whose scheduler closes under a running task (Ctrl-C) logs its
                # failed heartbeat as an ERROR with a traceback; a run's own failure reaches the
                # client as the future's exception (the row's "error"), not through these logs
                dashboard_address=None, silence_logs=logging.CRITICAL,
            )
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=30)
    futures = []
    try:
        by_key = {}
        for task in tasks:
            fut = client.submit(runner, task, key=f"breaker-run-{task.seed}-{task.index}", pure=False)
            futures.append(fut)
            by_key[fut.key] = task
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as err:  # a worker died under the run
                task = by_key[fut.key]
                row = {"index": task.index, "seed": task.seed, "meets_targets": False, "completed": False,
                       "error": f"{type(err).__name__}: {err}".replace("\n", " ")}
            add(row)
    finally:
        if futures:
            client.cancel(futures)
        client.close()
        if cluster is not None:
            cluster.close()


def make_tasks(
    boom_xml: str, site: Site, envelope: Envelope, targets: Iterable[int], runs: int, seed: int,
    max_time_s: float = 400.0, indices: Iterable[int] | None = None, commission: bool = False,
) -> list[RunTask]:
    """The campaign's tasks (all ``runs``, or only ``indices``)."""
    cells = tuple(int(t) for t in targets)
    which = range(runs) if indices is None else indices
    return [RunTask(int(i), int(seed), boom_xml, site, envelope, cells, max_time_s, commission) for i in which]

"""The hydraulic boom simulator: a :class:`~breaker.plants.Plant` built from the boom's URDF.

Where each part of the physics lives:

* :mod:`~breaker.plants.sim.circuit`: per actuator, valve spool, orifices, pump flow sharing,
  relief and anti-cavitation valves, leakage, chamber pressures, piston force, friction, end
  stops (the one kernel both integrators call),
* :mod:`~breaker.plants.sim.integrator`: the multibody (Pinocchio ABA on ``boom.model``,
  ``tau = J_c^T f``) and the linearly implicit step, fast (diagonal ``J_c``) and general,
* :mod:`~breaker.plants.sim.environment`: grid top at the site's height, rocks, hammer,
  injected tool force,
* :mod:`~breaker.plants.sim.sensors`: encoders and pressure transducers,
* :mod:`~breaker.plants.sim.truth`: the ground truth record.

Accuracy of the 2.5 ms step against a ten times finer one (tests/test_sim_physics.py):
about 1.5 mm of tool position over a 15 cm move under moderate valve commands (the test: under
2 mm, under 5 bar); hydraulic natural frequencies within 1 % of the closed form. Fast
overrunning motions that cavitate chambers are sensitive to the step (centimetres after
seconds), as the trapped oil then depends on the refill history.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, PlantFault
from breaker.model import Boom, Cylinder, RotaryMotor
from breaker.model.actuator import forces_for_torques
from breaker.model.boom_state import stroke_map_rows
from breaker.model.hydraulics import Hydraulics, read_hydraulics
from breaker.plants.plant import Plant
from breaker.plants.sim.circuit import Circuit
from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.contact import tool_tip_radius
from breaker.plants.sim.convex_rock import ConvexRock
from breaker.plants.sim.environment import Environment
from breaker.plants.sim.integrator import FastIntegrator, GeneralIntegrator, State
from breaker.plants.sim.rock import Rock
from breaker.plants.sim.sensors import Sensors
from breaker.plants.sim.step_kernels import period_end
from breaker.plants.sim.thermal import OilThermal
from breaker.plants.sim.truth import SimTruth, frozen
from breaker.signals import Command, SensorSample


def _boom_hydraulics(boom: Boom) -> Hydraulics:
    """The boom's ``<breaker:hydraulics>``, read once (the model's cached property when it has one)."""
    cached = getattr(boom, "hydraulics", None)
    return cached if isinstance(cached, Hydraulics) else read_hydraulics(boom.description)


class Simulator(Plant):
    """A simulated hydraulic boom behind the plant interface.

    Args:
        boom: The boom model.
        config: Simulator settings (the grid height among them: pass the site's
            ``grid_top_z_m`` as ``SimConfig.grid_top_z``).
        rocks: Rocks on the grid: flat discs or convex rocks.
        seed: Seed of the sensor noise and the rocks' break times.
        q0: Initial joint positions (rad); the boom's neutral posture when None.
        v0: Initial joint velocities (rad/s); zero when None.
        hydraulics: Hydraulic parameters; the boom's own (from its URDF) when None.
        initial_pressures: ``"hold"`` (the static holding pressures at ``q0``, the low side
            at ``config.hold_low_pressure``), ``"tank"`` (all chambers at tank pressure), or a
            pair of arrays ``(p1, p2)`` (Pa).
        control_period: The control period (s), a whole multiple of the physics step.

    Raises:
        InvalidParameter: Bad settings (names the value and what is allowed).
        ModelError: The boom's URDF lacks valid hydraulic parameters.

    :meth:`advance` raises :class:`~breaker.errors.PlantFault` if the state ever turns
    non-finite; the fault is latched (valves neutral, hammer off, in every later sample).
    Ground truth is :attr:`truth`; :meth:`set_tool_force` injects a force at the tool tip.

    The hydraulics' ``command_delay`` (rounded to whole control periods) holds every spool
    set-point back that long before the valves see it (a fault or a disabled command still
    closes the valves at once: the valve node's enable line is not in the delayed path).
    """

    def __init__(
        self,
        boom: Boom,
        config: SimConfig | None = None,
        rocks: Sequence[Rock | ConvexRock] = (),
        seed: int = 0,
        q0: np.ndarray | Sequence[float] | None = None,
        v0: np.ndarray | Sequence[float] | None = None,
        hydraulics: Hydraulics | None = None,
        initial_pressures: str | tuple[Sequence[float], Sequence[float]] = "hold",
        control_period: float = 0.01,
    ):
        super().__init__(boom, control_period)
        self.config = cfg = SimConfig() if config is None else config
        self.hydraulics = hyd = _boom_hydraulics(boom) if hydraulics is None else hydraulics
        if len(hyd.actuators) != len(boom.actuators):
            raise InvalidParameter(
                "hydraulics", f"{len(hyd.actuators)} actuators", f"one per actuator of the boom ({len(boom.actuators)})"
            )
        n_sub = round(self.control_period / cfg.physics_step)
        if n_sub < 1 or abs(n_sub * cfg.physics_step - self.control_period) > 1e-9:
            raise InvalidParameter(
                "control_period", self.control_period,
                f"a whole multiple of SimConfig.physics_step {cfg.physics_step} s",
            )
        self._n_sub = n_sub
        self.command_delay_cycles = round(hyd.command_delay / self.control_period) if cfg.command_delay else 0
        self._pending: deque[np.ndarray] = deque(
            np.zeros(len(boom.actuators)) for _ in range(self.command_delay_cycles)
        )
        self._rng = np.random.default_rng(seed)
        self.model = pin.Model(boom.model)
        if not cfg.gravity:
            self.model.gravity.linear = np.zeros(3)
        self.nq = n = boom.nq
        self.nm = len(boom.actuators)
        frame = self.model.frames[boom.tool_frame]
        axis = np.array(frame.placement.rotation @ np.array(boom.description.tool_axis))
        closed_form = all(
            isinstance(a, RotaryMotor) or (isinstance(a, Cylinder) and a.triangle is not None)
            for a in boom.actuators
        )
        # the scalar step needs one actuator per joint (twin cylinders take the matrix step)
        fast = closed_form and cfg.fast_path and self.nm == n
        self.circuit = Circuit(boom, hyd, cfg, diagonal=fast)
        self.environment = env = Environment(  # draws break times
            cfg, hyd, rocks, self._rng, axis, tool_tip_radius(boom.description)
        )
        self._sensors = Sensors(cfg, self._rng, list(boom.actuator_names), self.circuit.ps, self.circuit.pt)
        #: Oil temperature, pump line and hammer circuit (:mod:`~breaker.plants.sim.thermal`).
        self.thermal = OilThermal(boom, hyd)

        q = boom.neutral() if q0 is None else np.array(q0, dtype=float)
        if q.shape != (n,):
            raise InvalidParameter("q0", q.shape, f"shape ({n},)")
        boom.check_joint_limits(q, tol=1e-9)
        v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
        if v.shape != (n,):
            raise InvalidParameter("v0", v.shape, f"shape ({n},)")
        self._state = State(q.copy(), v, self._initial_pressures(q, initial_pressures))
        self._kdata = boom.model.createData()
        self._fault: str | None = None
        self._truth_cache: tuple[tuple[int, bool, bytes], SimTruth] | None = None
        self._integrator: FastIntegrator | GeneralIntegrator
        if fast:
            self._integrator = FastIntegrator(boom, self.model, self.circuit, env, self._state.q)
        else:
            self._integrator = GeneralIntegrator(boom, self.model, self.circuit, env)
        self.data = self._integrator.data
        # the end of a period compiled (step_kernels.period_end) where the stroke map is inline
        sm, inline = stroke_map_rows(boom)
        self._end_rates, self._end_f = np.zeros(self.nm), np.zeros(self.nm)
        self._end = (
            (sm, self._state.buf, np.zeros(self.nm), np.zeros((self.nm, n)), self._end_rates, self._end_f,
             self.thermal._a1, self.thermal._a2)
            if inline else None
        )
        self._sample = self._take_sample()

    def _initial_pressures(self, q: np.ndarray, mode: str | tuple[Sequence[float], Sequence[float]]) -> np.ndarray:
        m = self.nm
        pt = self.circuit.pt
        if isinstance(mode, str):
            if mode == "tank":
                return np.full(2 * m, pt)
            if mode != "hold":
                raise InvalidParameter("initial_pressures", mode, "'hold', 'tank' or (p1, p2)")
            low = pt if self.config.hold_low_pressure is None else self.config.hold_low_pressure
            g = pin.computeGeneralizedGravity(self.model, self.model.createData(), q)
            f = forces_for_torques(self.boom.actuator_jacobian(q), g)  # twins share a joint's load
            a1, a2 = np.array(self.boom.area_1, dtype=float), np.array(self.boom.area_2, dtype=float)
            p1 = np.where(f >= 0.0, (f + a2 * low) / a1, low)
            p2 = np.where(f >= 0.0, low, (a1 * low - f) / a2)
            return np.concatenate([p1, p2])
        p1, p2 = (np.asarray(x, dtype=float) for x in mode)
        if p1.shape != (m,) or p2.shape != (m,):
            raise InvalidParameter("initial_pressures", (p1.shape, p2.shape), f"two arrays of shape ({m},)")
        return np.concatenate([p1, p2])

    # ------------------------------------------------------------------ public extras
    def set_tool_force(
        self, force: np.ndarray | Sequence[float] | Callable[[float], Sequence[float]] | None
    ) -> None:
        """Inject a force at the tool tip (N, base frame); None removes it.

        Args:
            force: A constant force, or a function of simulation time (s) returning one,
                evaluated at the start of every control period.

        Raises:
            InvalidParameter: Not three finite numbers (also when the function returns such).
        """
        env = self.environment
        if callable(force):
            env.f_ext_fn = force
            env.set_tool_force(force(env.t))
            return
        env.f_ext_fn = None
        env.set_tool_force(force)

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return self.environment.t

    @property
    def physics_step(self) -> float:
        """The fixed integration step (s)."""
        return self.circuit.h

    def set_rocks(self, rocks: Sequence[Rock | ConvexRock]) -> None:
        """Replace the rocks on the grid (a world that changed between two runs: fragments,
        slid rocks); the boom, its circuit and the clock go on. The tool must be off every rock."""
        self.environment.set_rocks(rocks, self._rng)
        self._truth_cache = None

    @property
    def truth(self) -> SimTruth:
        """Ground truth now (a snapshot; the same object until the simulator changes)."""
        env = self.environment
        key = (self._state.steps, env.hammer, env.f_ext.tobytes())
        if self._truth_cache is not None and self._truth_cache[0] == key:
            return self._truth_cache[1]
        truth = self._make_truth()
        self._truth_cache = (key, truth)
        return truth

    def _make_truth(self) -> SimTruth:
        m, s, env = self.nm, self._state, self.environment
        c, jc = self.boom.strokes_and_jacobian(s.q, self._kdata)
        pin.forwardKinematics(self.model, self._kdata, s.q)
        tool = self._kdata.oMi[self._integrator.tool_joint].act(self._integrator.tool_local)
        return SimTruth(
            time=env.t,
            q=frozen(s.q),
            v=frozen(s.v),
            p1=frozen(s.p[:m]),
            p2=frozen(s.p[m:]),
            spool=frozen(s.x),
            strokes=frozen(c),
            stroke_rates=frozen(jc @ s.v),
            actuator_forces=frozen(self.boom.piston_forces(s.p[:m], s.p[m:])),
            tool_position=frozen(tool),
            tool_force=frozen(env.tool_force),
            contact=env.contact,
            rocks=env.rock_states(),
            grid_impacts=env.grid_impacts,
            blank_firing_time=env.blank,
            first_contact_time=env.first_contact,
            hammer_on=env.hammer,
            external_force=frozen(env.f_ext),
        )

    def chamber_volumes(self) -> tuple[np.ndarray, np.ndarray]:
        """True chamber volumes (V_A, V_B) now (m^3), actuator order."""
        va, vb = self.circuit.volumes(self.boom.strokes_closed_form(self._state.q, self._kdata).tolist())
        return np.array(va), np.array(vb)

    # ------------------------------------------------------------------ plant hooks
    def _read(self) -> SensorSample:
        return self._sample

    def _write(self, command: Command) -> None:
        if self._fault is not None or not command.enable:
            self._state.u = np.zeros(self.nm)
            self.environment.hammer = False
            return
        spool = command.spool
        if self.command_delay_cycles:  # transport delay of the command path
            self._pending.append(np.array(spool, dtype=float))
            spool = self._pending.popleft()
        self._state.u = spool  # (copied into the state buffer)
        self.environment.hammer = bool(command.hammer_on)

    def _advance(self) -> None:
        env, s = self.environment, self._state
        if env.f_ext_fn is not None:
            env.set_tool_force(env.f_ext_fn(env.t))
        try:
            self._integrator.run(s, self._n_sub)
        except InvalidParameter as err:  # a joint left its mechanism's range (a linkage that cannot close)
            s.q[:] = math.nan
            mechanism = str(err)
        else:
            mechanism = ""
        end = period_end(*self._end) if self._end is not None and not mechanism else -1
        if end == 0:  # finite; the stroke rates and piston forces compiled (bitwise those below)
            piston_power = float(np.dot(self._end_f, self._end_rates))
            self.thermal.advance_power(self.control_period, piston_power, env.hammer, *self.circuit.pump)
            self._sample = self._take_sample()
            return
        if not (all(map(math.isfinite, s.q.tolist())) and all(map(math.isfinite, s.p.tolist()))):
            why = f"a joint left its mechanism's range: {mechanism}" if mechanism else "non-finite state"
            self._fault = f"simulation diverged at t = {env.t:.4f} s ({why})"
            s.u = np.zeros(self.nm)
            env.hammer = False
            self._sample = self._take_sample()
            raise PlantFault(self._fault)
        rates = self.boom.strokes_and_jacobian(s.q, self._kdata)[1] @ s.v
        self.thermal.advance(self.control_period, s.p, rates, env.hammer, *self.circuit.pump)
        self._sample = self._take_sample()

    def _take_sample(self) -> SensorSample:
        s, env, th = self._state, self.environment, self.thermal
        hydraulic = (th.supply_pressure, th.hammer_pressure(env.t, env.hammer), th.temperature)
        return self._sensors.sample(env.t, s.q, s.p, s.x, env.hammer, self._fault, hydraulic)

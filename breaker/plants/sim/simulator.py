"""The hydraulic boom simulator: a :class:`~breaker.plants.Plant` built from the boom's URDF.

Model
    * Multibody: Pinocchio's ABA on ``boom.model``; actuator forces enter as joint torques
      ``tau = J_c^T f``; every actuator has its end stops as stiff spring-dampers.
    * Per actuator two chambers, ``p_dot = B / V (Q - A c_dot)`` with ``V = V_dead + A x``
      (a motor's volumes are constant and its "area" is ``D / (2 pi)`` on the shaft), internal
      leakage ``C_L (p_A - p_B)``, and seal friction (Coulomb, static with a Stribeck curve,
      viscous, smoothed with tanh at zero velocity).
    * Per valve a closed-centre 4/3 spool with second-order dynamics (integrated exactly for a
      held set-point), a positive overlap per direction, turbulent orifice flow ``K_v x
      sqrt(dp)`` on each metering edge, smoothed to a linear law below ``orifice_smoothing``;
      load-check valves on the supply edges; a pressure-compensated pump at the supply pressure
      whose flow limit is shared by the sections (flow sharing: all supply edges are scaled
      down together); port relief and anti-cavitation valves on every chamber, which pass the
      pump flow at ``relief_override`` beyond their setting; pressures (gauge) floor at zero
      where a chamber cavitates.
    * Environment: the grid top at Z = 0 (a stiff spring-damper, touches counted as grid
      impacts), rocks (:class:`~breaker.plants.sim.rock.Rock`) as unilateral spring-dampers on
      the tool tip, which break after their drawn hammering time with enough feed force; the
      hammer adds a sinusoidal percussive force along the tool axis at its blow frequency and
      counts blank-firing time (hammer on, tool touching nothing); an injectable force at the
      tool tip.

Integration
    Fixed step ``SimConfig.physics_step`` (2.5 ms, four steps per 10 ms control period), a
    linearly implicit scheme built for the stiff parts, one ABA call per step:

    * position Verlet for the multibody: forces, Jacobians, gravity and Coriolis terms are
      evaluated at the half step ``q + h/2 v``, then ``q += h (v + dv / 2)`` (symplectic, so
      gravity and the static cylinder forces do not pump energy in),
    * the mechanical-hydraulic coupling (hydraulic stiffness ``B A^2 / V``), friction slopes,
      end stops and contacts are taken implicitly with weight 1/2 (the implicit midpoint rule
      of the linearised step: A-stable and free of numerical damping, so hydraulic ringing keeps
      its amplitude and energy is conserved),
    * the orifice, relief and leakage flows are linearised in each chamber's own pressure and
      taken backward-Euler (L-stable: a wide-open valve at a small pressure drop does not ring),
    * after the step, each cylinder chamber's pressure is corrected from the stroke change the
      step assumed (``h J_c v``) to the exact one and from the linear compression
      ``-B dV / V`` to the exact ``-B ln(1 + dV / V)``, so a closed chamber stays on its
      ``p(V)`` curve however long it is held,
    * the spool's second-order dynamics are integrated exactly for the held set-point; the
      spool position is explicit within a step.

    The implicit velocity step is ``(M + h/2 D) dv = h (tau - C v - G)`` with ``D`` the
    linearised actuator, friction and stop terms mapped through ``J_c``. Where ``J_c`` is
    diagonal (every cylinder spans exactly its joint, as in both shipped booms) ``D`` is a
    joint-space diagonal and is handed to Pinocchio as joint armature, so one ABA call solves
    it; a tool contact adds a rank-one term (Sherman-Morrison, two more ABA calls). Other booms
    take the general path (CRBA and a dense solve). The per-actuator arithmetic of the fast
    path runs on Python floats, faster than numpy for four actuators.

    Accuracy of the 2.5 ms step against a ten times finer one (tests/test_sim_physics.py):
    about 1.5 mm of tool position over a 15 cm move under moderate valve commands; hydraulic
    natural frequencies within 1 %. Fast overrunning motions that cavitate chambers are
    sensitive to the step (centimetres after seconds), as the trapped oil then depends on
    the refill history.

Sensors
    Sampled once per control period at its end: joint angles quantised to the encoder
    resolution, chamber pressures with a fixed seeded offset and seeded white noise. Ground
    truth is :attr:`Simulator.truth`, never in the :class:`~breaker.signals.SensorSample`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import expm

from breaker.errors import PlantError, PlantFault
from breaker.model import Boom, Cylinder, RotaryMotor
from breaker.model.hydraulics import Hydraulics, read_hydraulics
from breaker.plants.plant import Plant
from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.rock import Rock, RockState
from breaker.signals import Command, SensorSample

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_THETA = 0.5
_WORLD = pin.Convention.WORLD  # ABA that also leaves the joint placements oMi in data


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class SimTruth:
    """The simulator's ground truth at one instant (for tests and reports, not controllers).

    Arrays are read-only copies.

    Attributes:
        time: Simulation time (s).
        q: True joint positions (rad).
        v: True joint velocities (rad/s).
        p1: True port A (piston side) pressures (Pa), actuator order.
        p2: True port B (rod side) pressures (Pa).
        spool: Actual spool positions, fractions of travel.
        strokes: Actuator strokes (m; rad of shaft for motors).
        stroke_rates: Their rates (m/s; rad/s).
        actuator_forces: Hydraulic forces p1 A1 - p2 A2 (N; N m of shaft for motors).
        tool_position: Tool tip in the base frame (m).
        tool_force: Force of rocks and grid on the tool tip, base frame (N).
        contact: What the tool touches: ``"rock <i>"``, ``"grid"``, or None.
        rocks: State of every rock, in the order given.
        grid_impacts: Number of times the tool has touched the grid (a touch counts again only
            after the tip has risen ``SimConfig.impact_separation`` above it).
        blank_firing_time: Time the hammer was on while the tool touched nothing (s).
        first_contact_time: Time the tool first touched a rock or the grid (s), or None.
        hammer_on: Whether the hammer runs.
        external_force: The injected force at the tool tip (N).
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    spool: np.ndarray
    strokes: np.ndarray
    stroke_rates: np.ndarray
    actuator_forces: np.ndarray
    tool_position: np.ndarray
    tool_force: np.ndarray
    contact: str | None
    rocks: tuple[RockState, ...]
    grid_impacts: int
    blank_firing_time: float
    first_contact_time: float | None
    hammer_on: bool
    external_force: np.ndarray


class _RockRuntime:
    __slots__ = (
        "above", "break_time", "broken", "broken_at", "feed", "first_contact", "force", "hammered",
        "in_contact", "rock", "threshold",
    )

    def __init__(self, rock: Rock, break_time: float, threshold: float):
        self.rock = rock
        self.break_time = break_time
        self.threshold = threshold
        self.hammered = 0.0
        self.broken = False
        self.broken_at: float | None = None
        self.in_contact = False
        self.first_contact: float | None = None
        self.force = 0.0
        self.feed = 0.0
        self.above = True  # the tip came over the top face from above (contact may engage)


class Simulator(Plant):
    """A simulated hydraulic boom behind the plant interface.

    Args:
        boom: The boom model.
        config: Simulator settings.
        rocks: Rocks on the grid.
        seed: Seed of the sensor noise and the rocks' break times.
        q0: Initial joint positions (rad); the boom's neutral posture when None.
        v0: Initial joint velocities (rad/s); zero when None.
        hydraulics: Hydraulic parameters; read from the boom's URDF when None.
        initial_pressures: ``"hold"`` (the static holding pressures at ``q0``, the low side
            at ``config.hold_low_pressure``), ``"tank"`` (all chambers at tank pressure), or a
            pair of arrays ``(p1, p2)`` (Pa).
        control_period: The control period (s), a whole multiple of the physics step.

    Raises:
        PlantError: Bad settings (the message names the value and what is allowed).
        ModelError: The boom's URDF lacks valid hydraulic parameters.

    :meth:`advance` raises :class:`~breaker.errors.PlantFault` if the state ever turns
    non-finite; the fault is latched (valves neutral, hammer off, in every later sample).
    Ground truth is :attr:`truth`; :meth:`set_tool_force` injects a force at the tool tip.
    """

    def __init__(
        self,
        boom: Boom,
        config: SimConfig | None = None,
        rocks: Sequence[Rock] = (),
        seed: int = 0,
        q0: np.ndarray | Sequence[float] | None = None,
        v0: np.ndarray | Sequence[float] | None = None,
        hydraulics: Hydraulics | None = None,
        initial_pressures: str | tuple[Sequence[float], Sequence[float]] = "hold",
        control_period: float = 0.01,
    ):
        super().__init__(boom, control_period)
        self.config = cfg = SimConfig() if config is None else config
        self.hydraulics = hyd = read_hydraulics(boom.description) if hydraulics is None else hydraulics
        if len(hyd.actuators) != len(boom.actuators):
            raise PlantError(
                f"hydraulics has {len(hyd.actuators)} actuators, the boom {len(boom.actuators)}"
            )
        n_sub = round(self.control_period / cfg.physics_step)
        if n_sub < 1 or abs(n_sub * cfg.physics_step - self.control_period) > 1e-9:
            raise PlantError(
                f"control_period {self.control_period} s must be a whole multiple of "
                f"SimConfig.physics_step {cfg.physics_step} s"
            )
        self._n_sub = n_sub
        self._h = h = cfg.physics_step
        self._rng = np.random.default_rng(seed)

        # ---------------------------------------------------------------- multibody
        self.model = pin.Model(boom.model)
        if not cfg.gravity:
            self.model.gravity.linear = np.zeros(3)
        self.data = self.model.createData()
        self._jdata = self.model.createData()
        n = self.nq = boom.nq
        m = self.nm = len(boom.actuators)
        frame = self.model.frames[boom.tool_frame]
        self._tool_joint = int(frame.parentJoint)
        self._tool_frame = int(boom.tool_frame)
        self._tool_local = np.array(frame.placement.translation)
        self._tool_axis_joint = np.array(frame.placement.rotation @ np.array(boom.description.tool_axis))

        # ---------------------------------------------------------------- actuator geometry
        self._idx = np.array([a.index for a in boom.actuators])
        self._closed_form = all(
            isinstance(a, RotaryMotor) or (isinstance(a, Cylinder) and a.triangle is not None)
            for a in boom.actuators
        )
        k0 = np.ones(m)
        k1 = np.zeros(m)
        off = np.zeros(m)
        tri = np.zeros(m)
        gear = np.zeros(m)
        area_1 = np.array(boom.area_1, dtype=float)
        area_2 = np.array(boom.area_2, dtype=float)
        is_cyl = np.zeros(m, dtype=bool)
        for k, a in enumerate(boom.actuators):
            if isinstance(a, RotaryMotor):
                gear[k] = a.gear_ratio
            elif isinstance(a, Cylinder):
                is_cyl[k] = True
                t = a.triangle
                if t is not None:
                    k0[k] = t.a**2 + t.b**2 + t.dz**2
                    k1[k] = 2.0 * t.a * t.b
                    off[k] = t.beta - t.alpha
                    tri[k] = 1.0
        self._k0, self._k1, self._off, self._tri, self._gear = k0, k1, off, tri, gear
        self._c_lower = np.array(boom.c_lower, dtype=float)
        self._c_upper = np.array(boom.c_upper, dtype=float)
        self._area_1, self._area_2 = area_1, area_2
        self._is_cyl = is_cyl

        # ---------------------------------------------------------------- chambers (2m: A then B)
        dead_a = np.array([a.chambers.dead_volume_a for a in hyd.actuators])
        dead_b = np.array([a.chambers.dead_volume_b for a in hyd.actuators])
        cyl = is_cyl.astype(float)
        self._a_signed = np.concatenate([area_1, -area_2])
        self._v_const = np.concatenate(
            [dead_a - cyl * area_1 * self._c_lower, dead_b + cyl * area_2 * self._c_upper]
        )
        self._v_slope = np.concatenate([cyl * area_1, -cyl * area_2])
        self._dup = np.concatenate([np.arange(m), np.arange(m)])
        self._leak = np.array([a.chambers.leakage for a in hyd.actuators]) if cfg.leakage else np.zeros(m)
        self._bulk = hyd.bulk_modulus
        self._ps = min(hyd.supply_pressure, hyd.relief_pressure)
        self._pt = hyd.tank_pressure
        self._pr = hyd.relief_pressure
        self._qp = hyd.pump_flow
        self._kr = hyd.pump_flow / cfg.relief_override
        self._d0sq = cfg.orifice_smoothing**2

        # ---------------------------------------------------------------- valves
        kv = np.array([a.valve.flow_coefficient for a in hyd.actuators])
        self._kv = kv
        self._ov_ext = np.array([a.valve.overlap_extend for a in hyd.actuators])
        self._ov_ret = np.array([a.valve.overlap_retract for a in hyd.actuators])
        self._inv_ext = 1.0 / (1.0 - self._ov_ext)
        self._inv_ret = 1.0 / (1.0 - self._ov_ret)
        phi = np.zeros((m, 2, 2))
        gam = np.zeros((m, 2))
        for k, ah in enumerate(hyd.actuators):
            w, z = ah.valve.bandwidth, ah.valve.damping
            aug = np.zeros((3, 3))
            aug[0, 1] = 1.0
            aug[1, 0] = -w * w
            aug[1, 1] = -2.0 * z * w
            aug[1, 2] = w * w
            e = expm(aug * h)
            phi[k] = e[:2, :2]
            gam[k] = e[:2, 2]
        self._phi, self._gam = phi, gam

        # ---------------------------------------------------------------- friction and stops
        fr = [a.friction for a in hyd.actuators]
        on = 1.0 if cfg.friction else 0.0
        self._fc = on * np.array([f.coulomb for f in fr])
        self._fs = on * np.array([f.static for f in fr])
        self._vs = np.array([f.stribeck_velocity for f in fr])
        self._ve = np.array([f.smoothing_velocity for f in fr])
        self._fv = on * np.array([f.viscous for f in fr])
        self._ks = np.where(is_cyl, cfg.end_stop_stiffness, cfg.motor_stop_stiffness)
        self._ds = np.where(is_cyl, cfg.end_stop_damping, cfg.motor_stop_damping)

        # ---------------------------------------------------------------- hammer and environment
        self._blow_w = 2.0 * math.pi * hyd.hammer.blow_frequency
        # feed force: the contact force low-passed over one blow period
        self._feed_alpha = h / (h + 1.0 / hyd.hammer.blow_frequency)
        self._perc = hyd.hammer.percussive_force
        self._rocks: list[_RockRuntime] = []
        for rock in rocks:
            lo, hi = rock.break_range
            bt = lo if hi == lo else float(self._rng.uniform(lo, hi))
            thr = hyd.hammer.min_feed_force if rock.min_feed_force is None else rock.min_feed_force
            self._rocks.append(_RockRuntime(rock, bt, thr))
        floor = 0.0 if cfg.grid else -math.inf
        self._top_z = max([floor] + [r.rock.top_z for r in self._rocks])
        self._grid_contact = False
        self._grid_armed = True
        self._grid_impacts = 0
        self._blank = 0.0
        self._first_contact: float | None = None
        self._contact: str | None = None
        self._tool_force = np.zeros(3)
        self._rock_names = [f"rock {i}" for i in range(len(self._rocks))]
        self._f_ext = np.zeros(3)
        self._f_ext_xyz = (0.0, 0.0, 0.0)
        self._f_ext_fn: Callable[[float], Sequence[float]] | None = None
        self._ext_on = False

        # ---------------------------------------------------------------- sensors
        self._p_offset = self._rng.normal(0.0, cfg.pressure_offset, 2 * m) if cfg.pressure_offset > 0 else np.zeros(2 * m)

        # ---------------------------------------------------------------- state
        q = boom.neutral() if q0 is None else np.array(q0, dtype=float)
        if q.shape != (n,):
            raise PlantError(f"q0 must have shape ({n},), got {q.shape}")
        boom.check_joint_limits(q, tol=1e-9)
        self._q = q.copy()
        self._v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
        if self._v.shape != (n,):
            raise PlantError(f"v0 must have shape ({n},), got {self._v.shape}")
        self._p = self._initial_pressures(initial_pressures)
        self._x = np.zeros(m)
        self._xd = np.zeros(m)
        self._u = np.zeros(m)
        self._hammer = False
        self._t = 0.0
        self._steps = 0
        self._fault: str | None = None
        self._truth_cache: tuple[tuple[int, bool, bytes], SimTruth] | None = None
        self._c = np.zeros(m)
        self._cd = np.zeros(m)
        self._jc = np.zeros((m, n))
        self._kin(self._q, self._v)
        self._fast = self._closed_form and cfg.fast_path
        self._spool_keys = [f"spool_{name}" for name in boom.actuator_names]
        self._ps = float(self._ps)
        self._pt = float(self._pt)
        self._fast_setup()
        self._sample = self._take_sample()

    # ------------------------------------------------------------------ set-up helpers
    def _initial_pressures(self, mode: str | tuple[Sequence[float], Sequence[float]]) -> np.ndarray:
        m = self.nm
        pt = self._pt
        if isinstance(mode, str):
            if mode == "tank":
                return np.full(2 * m, pt)
            if mode != "hold":
                raise PlantError(f"initial_pressures must be 'hold', 'tank' or (p1, p2), got {mode!r}")
            low = pt if self.config.hold_low_pressure is None else self.config.hold_low_pressure
            data = self.model.createData()
            g = pin.computeGeneralizedGravity(self.model, data, self._q)
            jc = self.boom.actuator_jacobian(self._q)
            f = np.linalg.solve(jc.T, g)
            a1, a2 = self._area_1, self._area_2
            p1 = np.where(f >= 0.0, (f + a2 * low) / a1, low)
            p2 = np.where(f >= 0.0, low, (a1 * low - f) / a2)
            return np.concatenate([p1, p2])
        p1, p2 = (np.asarray(x, dtype=float) for x in mode)
        if p1.shape != (m,) or p2.shape != (m,):
            raise PlantError(f"initial pressures must be two arrays of shape ({m},)")
        return np.concatenate([p1, p2])

    def _kin(self, q: np.ndarray, v: np.ndarray) -> None:
        """Strokes, stroke rates and J_c at (q, v) into self._c, self._cd, self._jc."""
        if self._closed_form:
            qa = q[self._idx]
            arg = qa + self._off
            root = np.sqrt(self._k0 - self._k1 * np.cos(arg))
            self._c = self._gear * qa + self._tri * root
            jd = self._gear + self._tri * (0.5 * self._k1) * np.sin(arg) / root
            self._jc[:, :] = 0.0
            self._jc[np.arange(self.nm), self._idx] = jd
            self._cd = jd * v[self._idx]
        else:
            self._c = self.boom.strokes(q)
            self._jc = self.boom.actuator_jacobian(q)
            self._cd = self._jc @ v

    # ------------------------------------------------------------------ public extras
    def set_tool_force(
        self, force: np.ndarray | Sequence[float] | Callable[[float], Sequence[float]] | None
    ) -> None:
        """Inject a force at the tool tip (N, base frame); None removes it.

        Args:
            force: A constant force, or a function of simulation time (s) returning one,
                evaluated at the start of every control period.

        Raises:
            PlantError: Not three finite numbers (also when the function returns such).
        """
        if callable(force):
            self._f_ext_fn = force
            self._apply_tool_force(force(self._t))
            return
        self._f_ext_fn = None
        self._apply_tool_force(force)

    def _apply_tool_force(self, force: np.ndarray | Sequence[float] | None) -> None:
        if force is None:
            self._f_ext = np.zeros(3)
            self._f_ext_xyz = (0.0, 0.0, 0.0)
            self._ext_on = False
            return
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise PlantError(f"tool force must be three finite numbers (N), got {force!r}")
        self._f_ext = f.copy()
        self._f_ext_xyz = (float(f[0]), float(f[1]), float(f[2]))
        self._ext_on = bool(np.any(f != 0.0))

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return self._t

    @property
    def physics_step(self) -> float:
        """The fixed integration step (s)."""
        return self._h

    @property
    def truth(self) -> SimTruth:
        """Ground truth now (a snapshot; the same object until the simulator changes)."""
        key = (self._steps, self._hammer, self._f_ext.tobytes())
        if self._truth_cache is not None and self._truth_cache[0] == key:
            return self._truth_cache[1]
        truth = self._make_truth()
        self._truth_cache = (key, truth)
        return truth

    def _make_truth(self) -> SimTruth:
        m = self.nm
        self._kin(self._q, self._v)
        p = self._p
        pin.forwardKinematics(self.model, self._jdata, self._q)
        tool = self._jdata.oMi[self._tool_joint].act(self._tool_local)
        rocks = tuple(
            RockState(
                r.rock, r.break_time, r.hammered, r.broken, r.broken_at, r.in_contact, r.first_contact, r.force, r.feed
            )
            for r in self._rocks
        )
        return SimTruth(
            time=self._t,
            q=_frozen(self._q),
            v=_frozen(self._v),
            p1=_frozen(p[:m]),
            p2=_frozen(p[m:]),
            spool=_frozen(self._x),
            strokes=_frozen(self._c),
            stroke_rates=_frozen(self._cd),
            actuator_forces=_frozen(self._area_1 * p[:m] - self._area_2 * p[m:]),
            tool_position=_frozen(tool),
            tool_force=_frozen(self._tool_force),
            contact=self._contact,
            rocks=rocks,
            grid_impacts=self._grid_impacts,
            blank_firing_time=self._blank,
            first_contact_time=self._first_contact,
            hammer_on=self._hammer,
            external_force=_frozen(self._f_ext),
        )

    def chamber_volumes(self) -> tuple[np.ndarray, np.ndarray]:
        """True chamber volumes (V_A, V_B) now (m^3), actuator order."""
        self._kin(self._q, self._v)
        c2 = self._c[self._dup]
        vol = self._v_const + self._v_slope * c2
        return vol[: self.nm].copy(), vol[self.nm :].copy()

    # ------------------------------------------------------------------ plant hooks
    def _read(self) -> SensorSample:
        return self._sample

    def _write(self, command: Command) -> None:
        if self._fault is not None or not command.enable:
            self._u = np.zeros(self.nm)
            self._hammer = False
            return
        self._u = np.array(command.spool, dtype=float)
        self._hammer = bool(command.hammer_on)

    def _advance(self) -> None:
        if self._f_ext_fn is not None:
            self._apply_tool_force(self._f_ext_fn(self._t))
        if self._fast:
            self._run_fast(self._n_sub)
        else:
            for _ in range(self._n_sub):
                self._step()
        if not (np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._p))):
            self._fault = f"simulation diverged at t = {self._t:.4f} s (non-finite state)"
            self._u = np.zeros(self.nm)
            self._hammer = False
            self._sample = self._take_sample()
            raise PlantFault(self._fault)
        self._sample = self._take_sample()

    # ------------------------------------------------------------------ sensors
    def _take_sample(self) -> SensorSample:
        cfg = self.config
        m = self.nm
        if cfg.ideal_sensors:
            q = self._q.copy()
            p = self._p.copy()
        else:
            res = cfg.encoder_resolution
            q = np.round(self._q / res) * res if res > 0 else self._q.copy()
            p = self._p + self._p_offset
            if cfg.pressure_noise > 0:
                p = p + self._rng.normal(0.0, cfg.pressure_noise, 2 * m)
        extra = {"supply_pressure_pa": self._ps, "tank_pressure_pa": self._pt}
        extra.update(zip(self._spool_keys, self._x.tolist(), strict=True))
        return SensorSample(
            time=self._t, q=q, p1=p[:m].copy(), p2=p[m:].copy(), hammer_on=self._hammer,
            fault=self._fault, extra=extra,
        )

    # ------------------------------------------------------------------ one physics step
    def _step(self) -> None:
        h = self._h
        th = _THETA
        m = self.nm
        q, v, p = self._q, self._v, self._p
        self._kin(q, v)
        c = self._c.copy()  # strokes at q_n: the chamber volumes
        qm = q + (0.5 * h) * v  # position Verlet: forces and Jacobians at the half step
        self._kin(qm, v)
        c_mid, cd, jc = self._c, self._cd, self._jc
        c2 = c[self._dup]
        cd2 = cd[self._dup]

        # valves: effective openings per chamber (supply edge, tank edge)
        x = self._x
        xa = np.maximum(x - self._ov_ext, 0.0) * self._inv_ext * self._kv
        xb = np.maximum(-x - self._ov_ret, 0.0) * self._inv_ret * self._kv
        open_s = np.concatenate([xa, xb])
        open_t = np.concatenate([xb, xa])
        dp = np.concatenate([self._ps - p, p - self._pt])
        dpsq = dp * dp
        r = dpsq + self._d0sq
        r4 = r**-0.25
        g = dp * r4
        gd = (0.5 * dpsq + self._d0sq) * r4 / r
        gs = g[: 2 * m]
        gt = g[2 * m :]
        pos = gs > 0.0
        qs = open_s * np.where(pos, gs, 0.0)
        ss = open_s * np.where(pos, gd[: 2 * m], 0.0)
        total = float(qs.sum())
        if total > self._qp:
            scale = self._qp / total
            qs *= scale
            ss *= scale
        flow = qs - open_t * gt
        slope = -(ss + open_t * gd[2 * m :])
        if p.max() > self._pr or p.min() < self._pt:
            over = p - self._pr
            under = self._pt - p
            flow -= self._kr * np.maximum(over, 0.0)
            flow += self._kr * np.maximum(under, 0.0)
            slope -= self._kr * ((over > 0.0) | (under > 0.0))
        pa, pb = p[:m], p[m:]
        if self._leak.any():
            ql = self._leak * (pa - pb)
            flow[:m] -= ql
            flow[m:] += ql
            slope -= self._leak[self._dup]

        # chambers: gamma' = gamma / (1 - h gamma S), the pressure step without the velocity change
        vol = self._v_const + self._v_slope * c2
        gam = self._bulk / vol
        gam = gam / (1.0 - h * gam * slope)
        asg = self._a_signed
        dp0 = h * gam * (flow - asg * cd2)
        f_hyd = self._area_1 * pa - self._area_2 * pb
        df0 = asg * dp0
        df0 = df0[:m] + df0[m:]
        kh = asg * asg * gam
        kh = kh[:m] + kh[m:]

        # friction (smooth Stribeck) and its slope
        if self._fc.any() or self._fv.any():
            th_v = np.tanh(cd / self._ve)
            level = self._fc + (self._fs - self._fc) * np.exp(-((cd / self._vs) ** 2))
            f_fr = level * th_v + self._fv * cd
            d_fr = level * (1.0 - th_v * th_v) / self._ve + self._fv
        else:
            f_fr = 0.0
            d_fr = 0.0

        # end stops
        f = f_hyd - f_fr
        d_act = th * h * kh + d_fr
        r_act = df0
        hi = c_mid - self._c_upper
        lo = self._c_lower - c_mid
        if hi.max() > 0.0 or lo.max() > 0.0:
            act = (hi > 0.0) | (lo > 0.0)
            ks = self._ks * act
            ds = self._ds * act
            f = f - self._ks * np.maximum(hi, 0.0) + self._ks * np.maximum(lo, 0.0) - ds * cd
            d_act = d_act + ds + th * h * ks

        tau = jc.T @ f
        a = pin.aba(self.model, self.data, qm, v, tau, _WORLD)

        # environment at the tool tip (kinematics of q from ABA's forward pass)
        oMi = self.data.oMi[self._tool_joint]
        tool = oMi.act(self._tool_local)
        w = jc.T * d_act @ jc
        rhs = th * (jc.T @ r_act) - th * h * (w @ a)
        mass = pin.crba(self.model, self.data, qm)
        mass = np.triu(mass) + np.triu(mass, 1).T
        env = self._hammer or self._ext_on or tool[2] < self._top_z + 0.05
        if env:
            jt = pin.computeFrameJacobian(self.model, self._jdata, qm, self._tool_frame, _LWA)[:3]
            fz, kz, cz = self._contacts(float(tool[0]), float(tool[1]), float(tool[2]), float(jt[2] @ v))
            force = np.array([0.0, 0.0, fz]) + self._f_ext
            if self._hammer:
                axis = oMi.rotation @ self._tool_axis_joint
                force = force + (self._perc * math.sin(self._blow_w * (self._t + 0.5 * h))) * axis
            jz = jt[2]
            rhs = rhs + jt.T @ force
            if kz > 0.0 or cz > 0.0:
                dz = cz + th * h * kz
                rhs = rhs - th * h * dz * (jz @ a) * jz
                w = w + dz * np.outer(jz, jz)
        else:
            self._no_contact()
        delta = np.linalg.solve(mass + th * h * w, h * rhs)
        dv = h * a + delta
        dcd = jc @ dv
        c_pred = c + h * (jc @ (v + th * dv))
        p += dp0 - th * h * gam * asg * dcd[self._dup]
        q += h * (v + th * dv)
        v += dv
        # the stroke the pressures saw is corrected to the exact stroke change (oil is conserved)
        c_old = c
        self._kin(q, v)
        err = np.where(self._is_cyl, self._c - c_pred, 0.0)
        p -= gam * asg * err[self._dup]
        # and the linear compression -B dV / V to the exact -B ln(1 + dV / V)
        xv = self._v_slope * (self._c - c_old)[self._dup] / vol
        p += gam * vol * (xv - np.log1p(xv))
        np.maximum(p, 0.0, out=p)
        # spool: exact second-order response to the held set-point
        phi, gm = self._phi, self._gam
        x_new = phi[:, 0, 0] * x + phi[:, 0, 1] * self._xd + gm[:, 0] * self._u
        self._xd = phi[:, 1, 0] * x + phi[:, 1, 1] * self._xd + gm[:, 1] * self._u
        self._x = np.clip(x_new, -1.0, 1.0)
        self._account(h)
        self._t += h
        self._steps += 1

    # ------------------------------------------------------------------ fast path
    def _fast_setup(self) -> None:
        """Per-actuator constants as Python floats for the scalar step.

        For booms whose actuator Jacobian is diagonal (every cylinder spans exactly its joint,
        motors drive theirs through a gear), the implicit term ``h/2 J_c^T D J_c`` is diagonal
        in joint space and is handed to ABA as a joint armature: one ABA call then returns
        ``(M + h/2 D)^-1 (tau - C v - G)``, the whole linearly implicit velocity step. With four
        actuators, plain floats are faster than numpy arrays.
        """
        m = self.nm
        self._valve_rows = [
            (float(self._kv[k]), float(self._ov_ext[k]), float(self._inv_ext[k]),
             float(self._ov_ret[k]), float(self._inv_ret[k]))
            for k in range(m)
        ]
        rows = []
        for k in range(m):
            rows.append((
                int(self._idx[k]), bool(self._is_cyl[k]), float(self._gear[k]),
                float(self._k0[k]), float(self._k1[k]), float(self._off[k]),
                float(self._area_1[k]), float(self._area_2[k]),
                float(self._v_const[k]), float(self._v_slope[k]),
                float(self._v_const[m + k]), float(-self._v_slope[m + k]),
                float(self._c_lower[k]), float(self._c_upper[k]), float(self._leak[k]),
                float(self._fc[k]), float(self._fs[k]), float(self._vs[k]), float(self._ve[k]),
                float(self._fv[k]), float(self._ks[k]), float(self._ds[k]),
            ))
        self._rows = rows
        self._kin_rows = [r[:8] for r in rows]
        self._kin(self._q, self._v)
        self._fast_c: list[float] = self._c.tolist()
        self._spool_rows = [
            (float(self._phi[k, 0, 0]), float(self._phi[k, 0, 1]), float(self._phi[k, 1, 0]),
             float(self._phi[k, 1, 1]), float(self._gam[k, 0]), float(self._gam[k, 1]))
            for k in range(m)
        ]
        self._armature = self.model.armature  # a view: writes reach the model

    def _run_fast(self, steps: int) -> None:
        h = self._h
        th = _THETA
        thh = th * h
        ps, pt, pr, kr, qp = self._ps, self._pt, self._pr, self._kr, self._qp
        d0sq, bulk = self._d0sq, self._bulk
        model, data = self.model, self.data
        arm = self._armature
        m, n = self.nm, self.nq
        rows, vrows, srows = self._rows, self._valve_rows, self._spool_rows
        q, v = self._q, self._v
        p = self._p.tolist()
        x = self._x.tolist()
        xd = self._xd.tolist()
        u = self._u.tolist()
        top = self._top_z + 0.05
        tj, tl = self._tool_joint, self._tool_local
        sqrt, cos, sin, tanh, exp, log1p = math.sqrt, math.cos, math.sin, math.tanh, math.exp, math.log1p
        op_a = [0.0] * m
        op_b = [0.0] * m
        qs_a = [0.0] * m
        qs_b = [0.0] * m
        ss_a = [0.0] * m
        ss_b = [0.0] * m
        vol_a = [0.0] * m
        vol_b = [0.0] * m
        gam_a = [0.0] * m
        gam_b = [0.0] * m
        dp_a = [0.0] * m
        dp_b = [0.0] * m
        tau = [0.0] * n
        armd = [0.0] * n
        vn = [0.0] * n
        has_rocks = bool(self._rocks)
        cs = self._fast_c  # strokes at the current q, kept across calls
        jac = [0.0] * m
        krows = self._kin_rows
        for _ in range(steps):
            # supply edges first: the pump's flow limit is shared by all sections
            total = 0.0
            for k in range(m):
                kv, ove, ie, ovr, ir = vrows[k]
                xk = x[k]
                oa = (xk - ove) * ie * kv if xk > ove else 0.0
                ob = (-xk - ovr) * ir * kv if -xk > ovr else 0.0
                op_a[k] = oa
                op_b[k] = ob
                qa_ = qb_ = sa_ = sb_ = 0.0
                if oa > 0.0:
                    d = ps - p[k]
                    if d > 0.0:
                        r = d * d + d0sq
                        r4 = r**-0.25
                        qa_ = oa * d * r4
                        sa_ = oa * (0.5 * d * d + d0sq) * r4 / r
                if ob > 0.0:
                    d = ps - p[m + k]
                    if d > 0.0:
                        r = d * d + d0sq
                        r4 = r**-0.25
                        qb_ = ob * d * r4
                        sb_ = ob * (0.5 * d * d + d0sq) * r4 / r
                qs_a[k], qs_b[k], ss_a[k], ss_b[k] = qa_, qb_, sa_, sb_
                total += qa_ + qb_
            scale = qp / total if total > qp else 1.0
            vv = v.tolist()
            qm = q + (0.5 * h) * v  # position Verlet: forces and Jacobians at the half step
            qml = qm.tolist()
            for k in range(m):
                (i, cyl, gear, k0, k1, off, a1, a2, va0, sva, vb0, svb, clo, cup, leak,
                 fc, fs, vs, ve, fv, ks, ds) = rows[k]
                c = cs[k]  # at q_n: the chamber volumes
                if cyl:
                    arg = qml[i] + off
                    cm = sqrt(k0 - k1 * cos(arg))
                    j = 0.5 * k1 * sin(arg) / cm
                else:
                    cm = gear * qml[i]
                    j = gear
                cd = j * vv[i]
                pa = p[k]
                pb = p[m + k]
                fa = scale * qs_a[k]
                fb = scale * qs_b[k]
                sa = -scale * ss_a[k]
                sb = -scale * ss_b[k]
                oa = op_a[k]
                if oa > 0.0:  # B -> T
                    d = pb - pt
                    r = d * d + d0sq
                    r4 = r**-0.25
                    fb -= oa * d * r4
                    sb -= oa * (0.5 * d * d + d0sq) * r4 / r
                ob = op_b[k]
                if ob > 0.0:  # A -> T
                    d = pa - pt
                    r = d * d + d0sq
                    r4 = r**-0.25
                    fa -= ob * d * r4
                    sa -= ob * (0.5 * d * d + d0sq) * r4 / r
                if pa > pr:
                    fa -= kr * (pa - pr)
                    sa -= kr
                elif pa < pt:
                    fa += kr * (pt - pa)
                    sa -= kr
                if pb > pr:
                    fb -= kr * (pb - pr)
                    sb -= kr
                elif pb < pt:
                    fb += kr * (pt - pb)
                    sb -= kr
                if leak:
                    ql = leak * (pa - pb)
                    fa -= ql
                    fb += ql
                    sa -= leak
                    sb -= leak
                vola = va0 + sva * c
                volb = vb0 - svb * c
                ga = bulk / vola
                ga = ga / (1.0 - h * ga * sa)
                gb = bulk / volb
                gb = gb / (1.0 - h * gb * sb)
                vol_a[k] = vola
                vol_b[k] = volb
                da = h * ga * (fa - a1 * cd)
                db = h * gb * (fb + a2 * cd)
                f = a1 * pa - a2 * pb
                df0 = a1 * da - a2 * db
                dd = thh * (a1 * a1 * ga + a2 * a2 * gb)
                if fc or fv:
                    t = tanh(cd / ve)
                    lev = fc + (fs - fc) * exp(-(cd / vs) ** 2)
                    f -= lev * t + fv * cd
                    dd += lev * (1.0 - t * t) / ve + fv
                if cm > cup:
                    f -= ks * (cm - cup) + ds * cd
                    dd += ds + thh * ks
                elif cm < clo:
                    f += ks * (clo - cm) - ds * cd
                    dd += ds + thh * ks
                jac[k] = j
                gam_a[k] = ga
                gam_b[k] = gb
                dp_a[k] = da
                dp_b[k] = db
                tau[i] = j * (f + th * df0)
                armd[i] = thh * j * j * dd
            arm[:] = armd
            tau_in = np.array(tau)
            acc = pin.aba(model, data, qm, v, tau_in, _WORLD)
            tool = data.oMi[tj].act(tl)
            if self._hammer or self._ext_on or tool[2] < top:
                acc = self._fast_environment(qm, v, tau_in, acc, tool)
            else:
                self._no_contact()
            dvl = acc.tolist()
            qv = q.tolist()
            for i in range(n):
                dvi = h * dvl[i]
                dvl[i] = dvi
                qv[i] += h * (vv[i] + th * dvi)
                vn[i] = vv[i] + dvi
            q[:] = qv
            v[:] = vn
            for k in range(m):
                i, cyl, gear, k0, k1, off, a1, a2 = krows[k]
                j = jac[k]
                dcd = j * dvl[i]
                ga = gam_a[k]
                gb = gam_b[k]
                pa = p[k] + dp_a[k] - thh * ga * a1 * dcd
                pb = p[m + k] + dp_b[k] + thh * gb * a2 * dcd
                if cyl:
                    # kinematics at the new q; the stroke the pressures saw (h J_c v_mid) is
                    # corrected to the exact stroke change, so closed chambers conserve oil
                    arg = qv[i] + off
                    c = sqrt(k0 - k1 * cos(arg))
                    dc = c - cs[k]
                    err = dc - h * j * (vv[i] + th * dvl[i])
                    pa -= ga * a1 * err
                    pb += gb * a2 * err
                    # and the linear compression -B dV / V to the exact -B ln(1 + dV / V)
                    xa = a1 * dc / vol_a[k]
                    xb = -a2 * dc / vol_b[k]
                    pa += ga * vol_a[k] * (xa - log1p(xa))
                    pb += gb * vol_b[k] * (xb - log1p(xb))
                    cs[k] = c
                else:
                    cs[k] = gear * qv[i]
                p[k] = pa if pa > 0.0 else 0.0
                p[m + k] = pb if pb > 0.0 else 0.0
                xk, xdk, uk = x[k], xd[k], u[k]
                if xdk == 0.0 and xk == uk:
                    continue  # spool at rest on its set-point
                p11, p12, p21, p22, g1, g2 = srows[k]
                xn = p11 * xk + p12 * xdk + g1 * uk
                xdn = p21 * xk + p22 * xdk + g2 * uk
                if -1e-12 < xn - uk < 1e-12 and -1e-9 < xdn < 1e-9:
                    xn, xdn = uk, 0.0  # settled: snap to rest
                xd[k] = xdn
                x[k] = 1.0 if xn > 1.0 else (-1.0 if xn < -1.0 else xn)
            if has_rocks or self._hammer:
                self._account(h)
            self._t += h
            self._steps += 1
        self._p[:] = p
        self._x[:] = x
        self._xd[:] = xd

    def _fast_environment(
        self, q: np.ndarray, v: np.ndarray, tau_in: np.ndarray, acc: np.ndarray, tool: np.ndarray
    ) -> np.ndarray:
        """Add the tool-tip forces to a fast step: ``(A + s u u^T)^-1 b`` by Sherman-Morrison.

        ``A^-1`` is applied by ABA (with the step's armature): ``A^-1 x`` is the difference of
        two ABA calls whose torques differ by ``x``.
        """
        h, th = self._h, _THETA
        model, data = self.model, self.data
        jt = pin.computeFrameJacobian(model, self._jdata, q, self._tool_frame, _LWA)
        jz = jt[2]
        fz, kz, cz = self._contacts(float(tool[0]), float(tool[1]), float(tool[2]), float(jz @ v))
        fx, fy, fz_ext = self._f_ext_xyz
        fz += fz_ext
        if self._hammer:
            axis = data.oMi[self._tool_joint].rotation @ self._tool_axis_joint
            a = self._perc * math.sin(self._blow_w * (self._t + 0.5 * h))
            fx += a * float(axis[0])
            fy += a * float(axis[1])
            fz += a * float(axis[2])
        stiff = kz > 0.0 or cz > 0.0
        if fx == 0.0 and fy == 0.0:
            if not stiff:
                if fz == 0.0:
                    return acc
                return np.asarray(pin.aba(model, data, q, v, tau_in + fz * jz, _WORLD))
            y = pin.aba(model, data, q, v, tau_in + jz, _WORLD) - acc  # A^-1 J_z^T
            z = acc + fz * y
        else:
            tau_env = fx * jt[0] + fy * jt[1] + fz * jz
            z = pin.aba(model, data, q, v, tau_in + tau_env, _WORLD)
            if not stiff:
                return np.asarray(z)
            y = pin.aba(model, data, q, v, tau_in + jz, _WORLD) - acc
        s = th * h * (cz + th * h * kz)
        return np.asarray(z - (s * float(jz @ z) / (1.0 + s * float(jz @ y))) * y)

    # ------------------------------------------------------------------ environment
    def _no_contact(self) -> None:
        self._grid_armed = True
        for r in self._rocks:
            r.above = True
        if self._contact is None and not self._grid_contact:
            return
        self._grid_contact = False
        for r in self._rocks:
            r.in_contact = False
            r.force = 0.0
        self._tool_force[:] = 0.0
        self._contact = None

    def _contacts(self, x: float, y: float, z: float, zd: float) -> tuple[float, float, float]:
        """Vertical contact force on the tool tip at (x, y, z) moving at zd (N), and its
        stiffness (N/m) and damping (N s/m) along Z; updates the contact bookkeeping."""
        fz = 0.0
        kz = 0.0
        cz = 0.0
        contact: str | None = None
        for i, r in enumerate(self._rocks):
            rock = r.rock
            r.in_contact = False
            r.force = 0.0
            if z >= rock.top_z:
                r.above = True
                continue
            if (x - rock.x) ** 2 + (y - rock.y) ** 2 > rock.radius**2:
                r.above = False  # below the top beside the rock: it cannot engage from the side
                continue
            if r.broken or not r.above:
                continue
            fk = rock.stiffness * (rock.top_z - z) - rock.damping * zd
            if fk <= 0.0:
                continue
            r.in_contact = True
            r.force = fk
            if r.first_contact is None:
                r.first_contact = self._t
            fz += fk
            kz += rock.stiffness
            cz += rock.damping
            contact = self._rock_names[i]
        grid = False
        cfg = self.config
        if z < 0.0 and cfg.grid:
            fg = -cfg.grid_stiffness * z - cfg.grid_damping * zd
            if fg > 0.0:
                grid = True
                fz += fg
                kz += cfg.grid_stiffness
                cz += cfg.grid_damping
                contact = "grid" if contact is None else contact
        if grid and self._grid_armed:
            self._grid_impacts += 1
            self._grid_armed = False
        elif z > cfg.impact_separation:
            self._grid_armed = True
        self._grid_contact = grid
        if contact is not None and self._first_contact is None:
            self._first_contact = self._t
        self._contact = contact
        self._tool_force[2] = fz
        return fz, kz, cz

    def _account(self, h: float) -> None:
        alpha = self._feed_alpha
        for r in self._rocks:
            r.feed += alpha * (r.force - r.feed)
        if not self._hammer:
            return
        if self._contact is None:
            self._blank += h
            return
        for r in self._rocks:
            if r.in_contact and not r.broken and r.feed >= r.threshold:
                r.hammered += h
                if r.hammered >= r.break_time:
                    r.broken = True
                    r.broken_at = self._t + h

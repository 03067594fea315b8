"""The two integrators of the multibody and its hydraulic circuits; both call the one circuit kernel.

Fixed step ``SimConfig.physics_step``, a linearly implicit scheme built for the stiff parts, one
ABA call per step:

* position Verlet for the multibody: forces, Jacobians, gravity and Coriolis terms at the half
  step ``q + h/2 v``, then ``q += h (v + dv / 2)`` (symplectic: gravity and the static cylinder
  forces pump no energy in),
* the mechanical-hydraulic coupling (hydraulic stiffness ``B A^2 / V``), friction slopes, end
  stops and contacts implicit with weight 1/2 (the implicit midpoint rule of the linearised
  step: A-stable and free of numerical damping, so hydraulic ringing keeps its amplitude),
* the orifice, relief and leakage flows linearised in each chamber's own pressure and taken
  backward Euler (L-stable: a wide-open valve at a small pressure drop does not ring),
* after the step, the exact oil balance and the exact spool response
  (:meth:`~breaker.plants.sim.circuit.Circuit.settle`).

The implicit velocity step is ``(M + h/2 D) dv = h (tau - C v - G)`` with ``D`` the linearised
actuator terms mapped through ``J_c``. :class:`FastIntegrator` serves booms whose ``J_c`` is
diagonal (every cylinder spans exactly its joint): ``D`` is a joint-space diagonal handed to
Pinocchio as joint armature, so one ABA call solves the step; a tool contact adds a rank-one
term along the contact direction (Z, or a convex rock's face normal; Sherman-Morrison, two more
ABA calls). :class:`GeneralIntegrator` serves any boom (CRBA
and a dense solve); tests check that the two agree. The arithmetic between Pinocchio's calls is
compiled (:mod:`~breaker.plants.sim.step_kernels`, :mod:`~breaker.plants.sim.circuit_kernels`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter
from breaker.model import Boom
from breaker.model.boom_state import stroke_map_rows
from breaker.plants.sim.circuit import THETA, Circuit
from breaker.plants.sim.environment import Environment
from breaker.plants.sim.step_kernels import (
    fast_forces,
    fast_free_step,
    fast_settle,
    fast_settle_forces,
    general_free_step,
    general_layout,
    general_post,
    general_post_pre,
    general_pre,
    general_settle,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.Convention.WORLD  # ABA that also leaves the joint placements oMi in data


class State:
    """The simulator's integrated state (mutated in place by the integrators).

    All of it lives in one buffer :attr:`buf` (the compiled kernels take it whole); the
    attributes are views of it, written in place (assigning :attr:`u` copies into the buffer).

    Attributes:
        q: Joint positions (rad).
        v: Joint velocities (rad/s).
        p: Chamber pressures (Pa), all A chambers then all B chambers.
        x: Spool positions (fractions of travel).
        xd: Spool velocities (1/s).
        u: Spool set-points.
        steps: Physics steps taken.
    """

    __slots__ = ("_u", "buf", "p", "q", "steps", "v", "x", "xd")

    def __init__(self, q: np.ndarray, v: np.ndarray, p: np.ndarray):
        n, m = len(q), len(p) // 2
        self.buf = np.zeros(2 * n + 5 * m)
        b = self.buf
        self.q, self.v, self.p = b[:n], b[n : 2 * n], b[2 * n : 2 * n + 2 * m]
        self.x, self.xd, self._u = b[2 * n + 2 * m : 2 * n + 3 * m], b[2 * n + 3 * m : 2 * n + 4 * m], b[2 * n + 4 * m :]
        self.q[:] = q
        self.v[:] = v
        self.p[:] = p
        self.steps = 0

    @property
    def u(self) -> np.ndarray:
        """Spool set-points (a view of the buffer)."""
        return self._u

    @u.setter
    def u(self, value: np.ndarray) -> None:
        self._u[:] = value


class _Base:
    def __init__(self, boom: Boom, model: pin.Model, circuit: Circuit, env: Environment):
        self.boom = boom
        self.model = model
        self.data = model.createData()
        self._jdata = model.createData()
        self.circuit = circuit
        self.env = env
        self.h = circuit.h
        frame = model.frames[boom.tool_frame]
        self.tool_joint = int(frame.parentJoint)
        self._tool_frame = int(boom.tool_frame)
        self.tool_local = np.array(frame.placement.translation)
        self._probe = _tool_probe(model, self.data, self.tool_joint, self.tool_local)

    def _probe_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The compiled contact pre-check's arguments this period (the engage height written in),
        or None where the tool placement is not a live view."""
        if self._probe is None:
            return None
        self._probe[2][3] = self.env.engage_z + PROBE_SLACK
        return self._probe


#: The compiled pre-check leaves a step to Python's exact test (``SE3.act``, then the tool height
#: against ``Environment.engage_z``) within this height above the engage height (m): far above
#: any rounding difference of the two, so the contact decisions are Python's own.
PROBE_SLACK = 1e-6


def _tool_probe(
    model: pin.Model, data: pin.Data, joint: int, local: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Views of ABA's placement of the tool's joint (translation, rotation: ABA refills them)
    and the pre-check's constants (tool point in the joint, engage height + slack); None
    where Pinocchio hands out copies (then every step takes the exact test)."""
    placement = data.oMi[joint]
    t, r = placement.translation, placement.rotation
    probe = np.zeros(4)
    probe[:3] = local
    q0 = pin.neutral(model)
    for q in (q0, q0 + 0.1):
        pin.forwardKinematics(model, data, q)
        if not np.allclose(t + r @ local, data.oMi[joint].act(local), rtol=0.0, atol=1e-12):
            return None
    return t, r, probe


class GeneralIntegrator(_Base):
    """The matrix step for any boom: CRBA and a dense solve of ``M + h/2 J_c^T D J_c``.

    Compiled around Pinocchio's calls (:func:`~breaker.plants.sim.step_kernels.general_pre`,
    ABA and CRBA, :func:`~breaker.plants.sim.step_kernels.general_post`); the stroke map is
    inline where every actuator has a closed form, the model's own otherwise.
    """

    def __init__(self, boom: Boom, model: pin.Model, circuit: Circuit, env: Environment):
        super().__init__(boom, model, circuit, env)
        self._kdata = boom.model.createData()
        # CRBA fills the whole symmetric M (Pinocchio >= 3) or only its upper triangle
        mass = pin.crba(model, self.data, boom.neutral())
        self._mass_full = bool(np.array_equal(mass, mass.T))
        n, m = model.nv, circuit.m
        self._sm, self._inline = stroke_map_rows(boom)
        layout = general_layout(n, m)
        self._g = np.zeros(sum(size for _, size in layout.values()))
        self._part = {name: self._g[o : o + size] for name, (o, size) in layout.items()}
        self._part["jc"] = self._part["jc"].reshape(m, n)

    def run(self, s: State, steps: int) -> None:
        """Advance ``steps`` physics steps (the step's constants hoisted out of the loop)."""
        h = self.h
        model, data, env, circuit = self.model, self.data, self.env, self.circuit
        K, R, W, Z, G, SM, inline, part = circuit.K, circuit.R, circuit.W, s.buf, self._g, self._sm, self._inline, self._part
        q, v = s.q, s.v
        qm, tau = part["qm"], part["tau"]
        tj, tl = self.tool_joint, self.tool_local
        full = self._mass_full
        oMis = data.oMi  # (a reference: ABA refills it)
        # hammer, injected force and rocks change between periods only (Environment.active inlined)
        forced = env.hammer or env.ext_on
        engage = env.engage_z
        probe = None if forced else self._probe_args()  # (forced: every step evaluates the contact)
        accounting = bool(env.rocks) or env.hammer  # (nothing to account otherwise)
        if steps <= 0:
            return
        # inline stroke map: the next step's general_pre fused into this step's general_post
        ok = general_pre(K, R, W, Z, G, SM, True) if inline else True
        for i in range(steps):
            if not inline:  # the model's stroke map
                np.add(q, (0.5 * h) * v, out=qm)  # position Verlet: forces and Jacobians at the half step
                part["c"][:] = self.boom.strokes_and_jacobian(q, self._kdata)[0]  # at q_n: the chamber volumes
                c_mid, jc = self.boom.strokes_and_jacobian(qm, self._kdata)
                part["cm"][:] = c_mid
                part["jc"][:] = jc
                ok = general_pre(K, R, W, Z, G, SM, False)
            if not ok:
                raise InvalidParameter("joint angles", q.tolist(), "angles at which every linkage closes")
            a = pin.aba(model, data, qm, v, tau, _WORLD)
            mass = pin.crba(model, data, qm)
            if not full:
                mass = np.triu(mass) + np.triu(mass, 1).T
            mass = np.ascontiguousarray(mass)
            more = inline and i + 1 < steps
            done = -1
            try:
                if probe is not None:  # the step without contact compiled whole, where the tool is high
                    done = general_free_step(K, R, W, Z, G, SM, a, mass, inline, more, *probe)
                if done < 0:
                    oMi = oMis[tj]  # kinematics of q_mid from ABA's forward pass
                    tool = oMi.act(tl)
                    if forced or tool[2] < engage:
                        contact = self._contact(qm, v, tool, oMi)
                    else:
                        env.no_contact()
                        contact = 0
                    if more:
                        ok = general_post_pre(K, R, W, Z, G, SM, a, mass, contact)
                    else:
                        general_post(K, R, W, Z, G, SM, a, mass, contact, inline)
                else:
                    env.no_contact()
                    ok = done == 1
            except np.linalg.LinAlgError:  # a singular step: reported as a divergence (PlantFault)
                q[:] = math.nan
                if more:
                    ok = general_pre(K, R, W, Z, G, SM, True)
            if not inline:
                part["cn"][:] = self.boom.strokes_closed_form(q, self._kdata)
                general_settle(K, R, W, Z, G)
            if accounting:
                env.account(h)
            env.t += h
            s.steps += 1

    def _contact(self, qm: np.ndarray, v: np.ndarray, tool: np.ndarray, oMi: pin.SE3) -> int:
        """The tool-tip force of a general step into the work buffer: 1 the joint torques
        ``G["fenv"]``; 2 also the implicit contact term ``G["dz"]`` along ``G["jn"]``."""
        h, env, part = self.h, self.env, self._part
        jt = pin.computeFrameJacobian(self.model, self._jdata, qm, self._tool_frame, _LWA)[:3]
        jz = jt[2]
        vxy = (float(jt[0] @ v), float(jt[1] @ v)) if env.needs_velocity else (0.0, 0.0)
        fx, fy, fz, kz, cz = env.tip_force(tool, float(jz @ v), oMi, h, vxy)
        part["fenv"][:] = jt.T @ np.array([fx, fy, fz])
        if kz > 0.0 or cz > 0.0:
            part["jn"][:] = jz if env.normal is None else np.array(env.normal) @ jt  # the implicit contact direction
            part["dz"][0] = cz + THETA * h * kz
            return 2
        return 1


class FastIntegrator(_Base):
    """The scalar step for booms whose ``J_c`` is diagonal, the implicit term as ABA armature.

    ``h/2 J_c^T D J_c`` is diagonal in joint space and is handed to ABA as a joint armature: one
    ABA call then returns ``(M + h/2 D)^-1 (tau - C v - G)``, the whole linearly implicit
    velocity step. The step is two compiled kernels around that ABA call
    (:func:`~breaker.plants.sim.step_kernels.fast_forces`,
    :func:`~breaker.plants.sim.step_kernels.fast_settle`; fused across steps, see
    :mod:`~breaker.plants.sim.step_kernels`).
    """

    def __init__(self, boom: Boom, model: pin.Model, circuit: Circuit, env: Environment, q: np.ndarray):
        super().__init__(boom, model, circuit, env)
        circuit.strokes[:] = boom.strokes_closed_form(q)  # the strokes at the current q
        self._armature = model.armature  # a view: the kernel's writes reach the model
        self._qm = np.zeros(model.nv)
        self._scratch = np.zeros(2 * model.nv)

    def run(self, s: State, steps: int) -> None:
        """Advance ``steps`` physics steps (two compiled kernels and one ABA call each)."""
        h = self.h
        model, data, env, circuit = self.model, self.data, self.env, self.circuit
        K, R, W, Z = circuit.K, circuit.R, circuit.W, s.buf
        arm, qm, tau, scratch = self._armature, self._qm, circuit.tau, self._scratch
        v = s.v
        tj, tl = self.tool_joint, self.tool_local
        engage = env.engage_z
        oMis = data.oMi  # (a reference: ABA refills it)
        # hammer, injected force and rocks change between periods only (Environment.active inlined)
        forced = env.hammer or env.ext_on
        probe = None if forced else self._probe_args()  # (forced: every step evaluates the contact)
        accounting = bool(env.rocks) or env.hammer
        if steps <= 0:
            return
        fast_forces(K, R, W, Z, qm, tau, arm)  # qm = q + h/2 v, the joint torques and armature there
        for i in range(steps):
            acc = pin.aba(model, data, qm, v, tau, _WORLD)
            more = i + 1 < steps
            # the step without contact compiled whole where the tool is high (position Verlet, the
            # circuit's settle, the next step's fast_forces); else the exact contact test first
            if probe is not None and fast_free_step(K, R, W, Z, acc, scratch, qm, tau, arm, more, *probe):
                env.no_contact()
            else:
                tool = oMis[tj].act(tl)
                if forced or tool[2] < engage:
                    acc = self._environment(qm, v, tau, acc, tool)
                else:
                    env.no_contact()
                if more:
                    fast_settle_forces(K, R, W, Z, acc, scratch, qm, tau, arm)
                else:
                    fast_settle(K, R, W, Z, acc, scratch)
            if accounting:
                env.account(h)
            env.t += h
            s.steps += 1

    def _environment(
        self, q: np.ndarray, v: np.ndarray, tau_in: np.ndarray, acc: np.ndarray, tool: np.ndarray
    ) -> np.ndarray:
        """Add the tool-tip forces to a fast step: ``(A + s u u^T)^-1 b`` by Sherman-Morrison.

        ``A^-1`` is applied by ABA (with the step's armature): ``A^-1 x`` is the difference of
        two ABA calls whose torques differ by ``x``.
        """
        h, th = self.h, THETA
        model, data = self.model, self.data
        env = self.env
        jt = pin.computeFrameJacobian(model, self._jdata, q, self._tool_frame, _LWA)
        jz = jt[2]
        vxy = (float(jt[0] @ v), float(jt[1] @ v)) if env.needs_velocity else (0.0, 0.0)
        fx, fy, fz, kz, cz = env.tip_force(tool, float(jz @ v), data.oMi[self.tool_joint], h, vxy)
        stiff = kz > 0.0 or cz > 0.0
        n = env.normal
        if fx == 0.0 and fy == 0.0 and n is None:
            if not stiff:
                if fz == 0.0:
                    return acc
                return np.asarray(pin.aba(model, data, q, v, tau_in + fz * jz, _WORLD))
            y = pin.aba(model, data, q, v, tau_in + jz, _WORLD) - acc  # A^-1 J_z^T
            z = acc + fz * y
            jn = jz
        else:
            tau_env = fx * jt[0] + fy * jt[1] + fz * jz
            z = pin.aba(model, data, q, v, tau_in + tau_env, _WORLD)
            if not stiff:
                return np.asarray(z)
            # the implicit contact direction: Z, or the normal of a convex rock's face
            jn = jz if n is None else n[0] * jt[0] + n[1] * jt[1] + n[2] * jz
            y = pin.aba(model, data, q, v, tau_in + jn, _WORLD) - acc
        s = th * h * (cz + th * h * kz)
        return np.asarray(z - (s * float(jn @ z) / (1.0 + s * float(jn @ y))) * y)


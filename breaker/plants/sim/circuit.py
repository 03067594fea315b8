"""The hydraulic circuit of every actuator, written once: the kernel both integrators call.

Per actuator (cylinder, or motor with its shaft as the "stroke"):

* a closed-centre 4/3 valve spool with second-order dynamics, integrated exactly for a held
  set-point, and a positive overlap per direction,
* turbulent orifice flow ``K_v x sqrt(dp)`` on each metering edge, smoothed to a linear law
  below ``SimConfig.orifice_smoothing``; load-check valves on the supply edges; the pump's flow
  limit shared by the sections (all supply edges scaled down together),
* port relief and anti-cavitation valves on both chambers (the pump flow at
  ``SimConfig.relief_override`` beyond their setting), internal leakage ``C_L (p_A - p_B)``,
* chamber pressures ``p_dot = B / V (Q - A c_dot)`` with ``V = V_dead + A x`` (a motor's
  volumes are constant), flows linearised in the chamber's own pressure (backward Euler),
* the piston force ``p1 A1 - p2 A2`` (:meth:`breaker.model.Actuator.force`), seal friction
  (Coulomb, static with a Stribeck curve, viscous, tanh-smoothed), end stops as stiff
  spring-dampers,
* after the multibody step, the exact oil balance: the stroke change the step assumed is
  corrected to the real one and the linear compression ``-B dV / V`` to ``-B ln(1 + dV / V)``.

:meth:`Circuit.forces` runs before the multibody step (strokes, rates and pressures in; actuator
forces, their implicit slopes and the pressure steps out), :meth:`Circuit.settle` after it. The
arithmetic runs on Python floats: for a handful of actuators it is several times faster than
numpy, and the fast integrator's speed is the simulator's.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from breaker.model import Boom, Cylinder
from breaker.model.hydraulics import Hydraulics
from breaker.plants.sim.config import SimConfig

THETA = 0.5
"""Implicit weight of the linearised coupling, stops and contacts (the implicit midpoint rule)."""


class Circuit:
    """The hydraulic circuits of a boom's actuators: constants and per-step kernel.

    Args:
        boom: The boom (areas and stroke limits).
        hydraulics: Its hydraulic parameters.
        config: Simulator settings (switches, smoothing, stops).

    Attributes:
        f: Actuator forces of the last :meth:`forces` call without the implicit pressure step
            (N; N m of shaft): ``p1 A1 - p2 A2`` minus friction and end-stop forces.
        df0: Force change from the pressure step at constant velocity (N).
        dd: Linearised stiffness-times-step plus damping of the actuator
            (``theta h B A^2 / V`` + friction slope + stops) (N s/m).
    """

    def __init__(self, boom: Boom, hydraulics: Hydraulics, config: SimConfig):
        cfg, hyd = config, hydraulics
        self.h = h = cfg.physics_step
        self.m = m = len(boom.actuators)
        self.ps = float(min(hyd.supply_pressure, hyd.relief_pressure))
        self.pt = float(hyd.tank_pressure)
        self.pr = float(hyd.relief_pressure)
        self.qp = float(hyd.pump_flow)
        self.kr = float(hyd.pump_flow / cfg.relief_override)
        self.d0sq = float(cfg.orifice_smoothing**2)
        self.bulk = float(hyd.bulk_modulus)
        on = 1.0 if cfg.friction else 0.0
        self.rows: list[tuple[float, ...]] = []
        self.valves: list[tuple[float, float, float, float, float]] = []
        self.spools: list[tuple[float, float, float, float, float, float]] = []
        self.is_cyl: list[bool] = []
        for act, ah in zip(boom.actuators, hyd.actuators, strict=True):
            cyl = isinstance(act, Cylinder)
            self.is_cyl.append(cyl)
            a1, a2 = float(act.area_1), float(act.area_2)
            ch, fr, va = ah.chambers, ah.friction, ah.valve
            dead_a, dead_b = float(ch.dead_volume_a), float(ch.dead_volume_b)
            self.rows.append((
                a1, a2,
                dead_a - a1 * act.lower if cyl else dead_a, a1 if cyl else 0.0,
                dead_b + a2 * act.upper if cyl else dead_b, a2 if cyl else 0.0,
                float(act.lower), float(act.upper), float(ch.leakage) if cfg.leakage else 0.0,
                on * fr.coulomb, on * fr.static, float(fr.stribeck_velocity),
                float(fr.smoothing_velocity), on * fr.viscous,
                float(cfg.end_stop_stiffness if cyl else cfg.motor_stop_stiffness),
                float(cfg.end_stop_damping if cyl else cfg.motor_stop_damping),
            ))
            ove, ovr = float(va.overlap_extend), float(va.overlap_retract)
            self.valves.append((float(va.flow_coefficient), ove, 1.0 / (1.0 - ove), ovr, 1.0 / (1.0 - ovr)))
            w, z = va.bandwidth, va.damping
            aug = np.zeros((3, 3))
            aug[0, 1] = 1.0
            aug[1, 0] = -w * w
            aug[1, 2] = w * w
            aug[1, 1] = -2.0 * z * w
            e = expm(aug * h)
            self.spools.append(
                (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]), float(e[0, 2]), float(e[1, 2]))
            )
        def zeros() -> list[float]:
            return [0.0] * m

        self.f, self.df0, self.dd = zeros(), zeros(), zeros()
        self._ga, self._gb, self._da, self._db = zeros(), zeros(), zeros(), zeros()
        self._vol_a, self._vol_b = zeros(), zeros()
        self._open_a, self._open_b = zeros(), zeros()
        self._qs_a, self._qs_b, self._ss_a, self._ss_b = zeros(), zeros(), zeros(), zeros()

    def volumes(self, c: list[float]) -> tuple[list[float], list[float]]:
        """Chamber volumes (V_A, V_B) (m^3) at strokes ``c`` (m; rad for motors)."""
        va = [r[2] + r[3] * ck for r, ck in zip(self.rows, c, strict=True)]
        vb = [r[4] - r[5] * ck for r, ck in zip(self.rows, c, strict=True)]
        return va, vb

    def forces(self, x: list[float], p: list[float], c: list[float], cm: list[float], cd: list[float]) -> None:
        """One step's actuator forces and pressure steps into :attr:`f`, :attr:`df0`, :attr:`dd`.

        Args:
            x: Spool positions (fractions of travel).
            p: Chamber pressures (Pa), all A chambers then all B chambers.
            c: Strokes at the step's start (m; rad): the chamber volumes.
            cm: Strokes at the half step (m; rad): the end stops.
            cd: Stroke rates at the half step (m/s; rad/s).
        """
        m = self.m
        h = self.h
        thh = THETA * h
        ps, pt, pr, kr, qp, d0sq, bulk = self.ps, self.pt, self.pr, self.kr, self.qp, self.d0sq, self.bulk
        op_a, op_b = self._open_a, self._open_b
        qs_a, qs_b, ss_a, ss_b = self._qs_a, self._qs_b, self._ss_a, self._ss_b
        ga_, gb_, da_, db_, vol_a, vol_b = self._ga, self._gb, self._da, self._db, self._vol_a, self._vol_b
        f_, df0_, dd_ = self.f, self.df0, self.dd
        tanh, exp = math.tanh, math.exp
        # supply edges first: the pump's flow limit is shared by all sections
        total = 0.0
        vrows = self.valves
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
                if d > 0.0:  # the load-check valve blocks reverse flow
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
        rows = self.rows
        for k in range(m):
            a1, a2, va0, sva, vb0, svb, clo, cup, leak, fc, fs, vs, ve, fv, ks, ds = rows[k]
            ck = c[k]
            cdk = cd[k]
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
            if pa > pr:  # port relief
                fa -= kr * (pa - pr)
                sa -= kr
            elif pa < pt:  # anti-cavitation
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
            # chambers: gamma' = gamma / (1 - h gamma S), the pressure step without the velocity change
            vola = va0 + sva * ck
            volb = vb0 - svb * ck
            ga = bulk / vola
            ga = ga / (1.0 - h * ga * sa)
            gb = bulk / volb
            gb = gb / (1.0 - h * gb * sb)
            vol_a[k] = vola
            vol_b[k] = volb
            da = h * ga * (fa - a1 * cdk)
            db = h * gb * (fb + a2 * cdk)
            f = a1 * pa - a2 * pb  # the piston force, Actuator.force inlined
            dd = thh * (a1 * a1 * ga + a2 * a2 * gb)
            if fc or fv:  # seal friction, smooth Stribeck
                t = tanh(cdk / ve)
                lev = fc + (fs - fc) * exp(-((cdk / vs) ** 2))
                f -= lev * t + fv * cdk
                dd += lev * (1.0 - t * t) / ve + fv
            cmk = cm[k]
            if cmk > cup:  # end stops
                f -= ks * (cmk - cup) + ds * cdk
                dd += ds + thh * ks
            elif cmk < clo:
                f += ks * (clo - cmk) - ds * cdk
                dd += ds + thh * ks
            ga_[k] = ga
            gb_[k] = gb
            da_[k] = da
            db_[k] = db
            f_[k] = f
            df0_[k] = a1 * da - a2 * db
            dd_[k] = dd

    def settle(
        self, p: list[float], x: list[float], xd: list[float], u: list[float],
        dcd: list[float], dc: list[float], err: list[float],
    ) -> None:
        """Finish the step in place: pressures after the velocity change, exact oil balance, spools.

        Args:
            p: Chamber pressures (Pa), updated.
            x: Spool positions, updated.
            xd: Spool velocities (1/s), updated.
            u: Spool set-points.
            dcd: The step's stroke-rate change (m/s; rad/s).
            dc: The exact stroke change over the step (m; cylinders only).
            err: The exact stroke change minus the one the pressures saw (m; cylinders only).
        """
        m = self.m
        thh = THETA * self.h
        log1p = math.log1p
        rows, srows, is_cyl = self.rows, self.spools, self.is_cyl
        ga_, gb_, da_, db_, vol_a, vol_b = self._ga, self._gb, self._da, self._db, self._vol_a, self._vol_b
        for k in range(m):
            a1 = rows[k][0]
            a2 = rows[k][1]
            ga = ga_[k]
            gb = gb_[k]
            dcdk = dcd[k]
            pa = p[k] + da_[k] - thh * ga * a1 * dcdk
            pb = p[m + k] + db_[k] + thh * gb * a2 * dcdk
            if is_cyl[k]:
                # the stroke the pressures saw is corrected to the exact one (closed chambers
                # conserve oil) ...
                e = err[k]
                pa -= ga * a1 * e
                pb += gb * a2 * e
                # ... and the linear compression -B dV / V to the exact -B ln(1 + dV / V)
                dck = dc[k]
                xa = a1 * dck / vol_a[k]
                xb = -a2 * dck / vol_b[k]
                pa += ga * vol_a[k] * (xa - log1p(xa))
                pb += gb * vol_b[k] * (xb - log1p(xb))
            p[k] = pa if pa > 0.0 else 0.0  # gauge pressure floors where a chamber cavitates
            p[m + k] = pb if pb > 0.0 else 0.0
            # spool: exact second-order response to the held set-point
            xk, xdk, uk = x[k], xd[k], u[k]
            if xdk == 0.0 and xk == uk:
                continue  # at rest on its set-point
            p11, p12, p21, p22, g1, g2 = srows[k]
            xn = p11 * xk + p12 * xdk + g1 * uk
            xdn = p21 * xk + p22 * xdk + g2 * uk
            if -1e-12 < xn - uk < 1e-12 and -1e-9 < xdn < 1e-9:
                xn, xdn = uk, 0.0  # settled: snap to rest
            xd[k] = xdn
            x[k] = 1.0 if xn > 1.0 else (-1.0 if xn < -1.0 else xn)

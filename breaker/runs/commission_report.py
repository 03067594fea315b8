"""What ``breaker commission`` writes: the calibrated URDF and the report (JSON and text).

The calibrated URDF is the nominal file with only what commissioning measured changed:

* each ``<breaker:valve>``: ``overlap_extend`` and ``overlap_retract`` (a shared ``overlap``
  replaced by the two), ``nominal_flow`` the geometric mean of the two sides' measured flows,
  ``flow_gain_extend`` / ``flow_gain_retract`` each side's flow over it; edited in the text, so
  every comment and all formatting stay;
* ``<breaker:hydraulics bulk_modulus>``: the effective modulus of the oil-column test
  (:mod:`breaker.runs.commission_stiffness`), when any actuator gave it;
* the moving bodies' ``<inertial>`` and the friction's ``coulomb`` and ``viscous``, by
  :func:`breaker.identification.urdf_with_inertials` (comments kept).

Every reported value has its standard deviation and the nominal beside it.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from breaker.errors import ModelError
from breaker.identification import urdf_with_inertials, write_results
from breaker.runs.commission import CommissionResult
from breaker.runs.commission_valve import ValveMeasurement


def _set_attr(tag: str, name: str, value: float) -> str:
    text = f'{name}="{value:.6g}"'
    pattern = re.compile(rf'(\s){re.escape(name)}="[^"]*"')
    if pattern.search(tag):
        return pattern.sub(lambda m: m.group(1) + text, tag, count=1)
    return re.sub(r"\s*/>$", f" {text}/>", tag)


def _drop_attr(tag: str, name: str) -> str:
    return re.sub(rf'\s{re.escape(name)}="[^"]*"', "", tag)


def valves_urdf(xml: str, valves: tuple[ValveMeasurement, ...]) -> str:
    """The URDF text with the measured valves written into each ``<breaker:valve>``.

    Raises:
        ModelError: An actuator measured has no ``<breaker:valve>`` in the text.
    """
    by_actuator: dict[str, dict[str, ValveMeasurement]] = {}
    for m in valves:
        by_actuator.setdefault(m.actuator, {})[m.direction] = m
    out = xml
    for name, sides in by_actuator.items():
        block = re.search(
            rf'<breaker:actuator\s[^>]*name="{re.escape(name)}"[^>]*>.*?</breaker:actuator>', out, flags=re.S
        )
        tag = None if block is None else re.search(r"<breaker:valve\b[^>]*/>", block.group(0), flags=re.S)
        if block is None or tag is None:
            raise ModelError(f"actuator '{name}'", None, "no <breaker:valve .../> to calibrate")
        new = tag.group(0)
        if "extend" in sides and "retract" in sides:
            new = _drop_attr(new, "overlap")
            q_ext, q_ret = sides["extend"].flow, sides["retract"].flow
            qn = math.sqrt(q_ext * q_ret)
            new = _set_attr(new, "nominal_flow", qn)
            new = _drop_attr(new, "flow_gain")
            new = _set_attr(new, "flow_gain_extend", q_ext / qn)
            new = _set_attr(new, "flow_gain_retract", q_ret / qn)
        for direction, m in sides.items():
            new = _set_attr(new, f"overlap_{direction}", m.overlap)
        start = block.start() + tag.start()
        out = out[:start] + new + out[start + len(tag.group(0)):]
    return out


def modulus_urdf(xml: str, modulus: float) -> str:
    """The URDF text with ``bulk_modulus`` (Pa) set in its ``<breaker:hydraulics>``.

    Raises:
        ModelError: The text has no ``<breaker:hydraulics .../>``.
    """
    tag = re.search(r"<breaker:hydraulics\b[^>]*/>", xml, flags=re.S)
    if tag is None:
        raise ModelError("breaker:hydraulics", None, "no <breaker:hydraulics .../> to calibrate")
    return xml[: tag.start()] + _set_attr(tag.group(0), "bulk_modulus", modulus) + xml[tag.end():]


def calibrated_urdf(result: CommissionResult) -> str:
    """The calibrated URDF text: measured valves, identified inertials and friction."""
    ident = result.identification
    return urdf_with_inertials(result.calibrated_valves, ident.bodies, ident.friction)


def report_data(result: CommissionResult) -> dict[str, Any]:
    """The report as JSON-ready data: each value with its standard deviation and the nominal."""
    nominal = result.nominal
    hyd = nominal.hydraulics
    valves = []
    for m in result.valves:
        v = hyd.actuator(m.actuator).valve
        valves.append({
            "actuator": m.actuator, "direction": m.direction,
            "overlap": m.overlap, "overlap_std": m.overlap_std,
            "overlap_nominal": v.overlap_extend if m.direction == "extend" else v.overlap_retract,
            "flow_m3_s": m.flow, "flow_std_m3_s": m.flow_std, "flow_nominal_m3_s": v.nominal_flow,
            "threshold": m.threshold, "excursion": m.excursion, "returns": m.returns,
            "steps": [{"spool": u, "speed": s, "p_in_pa": p} for u, s, p in zip(m.spool, m.speed, m.p_in, strict=True)],
        })
    model = nominal.model
    bodies = [
        {"joint": b.joint, "mass_kg": b.mass, "mass_nominal_kg": float(model.inertias[model.getJointId(b.joint)].mass),
         "com_m": [float(x) for x in b.com]}
        for b in result.identification.bodies
    ]
    friction = [
        {"actuator": f.actuator, "coulomb": f.coulomb, "coulomb_std": float(f.std[0]),
         "coulomb_nominal": a.friction.coulomb, "viscous": f.viscous, "viscous_std": float(f.std[1]),
         "viscous_nominal": a.friction.viscous}
        for f, a in zip(result.identification.friction, hyd.actuators, strict=True)
    ]
    corr = result.sensor_correction()
    offsets = [
        {"actuator": name, "force_offset": float(f), "force_offset_std": float(s), "force_offset_nominal": 0.0,
         "p1_offset_pa": float(o1), "p1_offset_std_pa": float(s / a1), "rest_friction": float(r)}
        for name, f, s, o1, a1, r in zip(
            nominal.actuator_names, result.force_offset, result.force_offset_std, corr.p1_offset,
            np.asarray(nominal.area_1), result.rest_friction, strict=True,
        )
    ]
    ident = result.identification
    st = result.stiffness
    columns = None if st is None else {
        "modulus_pa": st.modulus, "modulus_nominal_pa": st.nominal_modulus, "identified": st.identified,
        "response_delay_s": st.response_delay_s if math.isfinite(st.response_delay_s) else None,
        "model_omega_rad_s": list(st.model_omega),
        "actuators": [
            {"actuator": m.actuator, "modulus_pa": m.modulus if m.used else None,
             "modulus_std_pa": m.modulus_std if m.used else None,
             "stiffness": None if m.fit is None else m.fit.stiffness, "r2": None if m.fit is None else m.fit.r2,
             "stroke_range": None if m.fit is None else m.fit.stroke_range,
             "omega_rad_s": m.omega if math.isfinite(m.omega) else None, "weight": m.weight, "note": m.note,
             "response_delay_s": m.delay_s if math.isfinite(m.delay_s) else None}
            for m in st.actuators
        ],
    }
    return {
        "boom": nominal.name,
        "rest": {"q_rad": result.rest.q.tolist(), "p1_pa": result.rest.p1.tolist(), "p2_pa": result.rest.p2.tolist(),
                 "noise_pa": result.rest.noise_pa, "motion_rad": result.rest.motion_rad},
        "valves": valves,
        "bodies": bodies,
        "friction": friction,
        "sensor_offsets": offsets,
        "oil_columns": columns,
        "identification": {"rows": ident.rows, "condition_number": ident.condition_number,
                           "residual_rms": ident.residual_rms.tolist(), "skipped": list(ident.skipped)},
    }


def report_text(data: dict[str, Any]) -> str:
    """The report as text, one table per step."""
    lines = [f"commissioning of {data['boom']}", "",
             f"rest: pressure noise {data['rest']['noise_pa']:.3g} Pa, motion {data['rest']['motion_rad']:.2g} rad", "",
             f"{'valve':<18}{'side':<8}{'overlap':>9}{'std':>8}{'nominal':>9}{'flow m3/s':>12}{'std':>10}{'nominal':>11}"]
    for v in data["valves"]:
        lines.append(
            f"{v['actuator']:<18}{v['direction']:<8}{v['overlap']:>9.4f}{v['overlap_std']:>8.4f}{v['overlap_nominal']:>9.4f}"
            f"{v['flow_m3_s']:>12.4e}{v['flow_std_m3_s']:>10.2e}{v['flow_nominal_m3_s']:>11.4e}"
        )
    lines += ["", f"{'body of joint':<18}{'mass kg':>10}{'nominal':>10}"]
    for b in data["bodies"]:
        lines.append(f"{b['joint']:<18}{b['mass_kg']:>10.2f}{b['mass_nominal_kg']:>10.2f}")
    lines += ["", f"{'actuator':<18}{'coulomb':>10}{'std':>9}{'nominal':>10}{'viscous':>11}{'std':>9}{'nominal':>10}"]
    for f in data["friction"]:
        lines.append(
            f"{f['actuator']:<18}{f['coulomb']:>10.4g}{f['coulomb_std']:>9.2g}{f['coulomb_nominal']:>10.4g}"
            f"{f['viscous']:>11.4g}{f['viscous_std']:>9.2g}{f['viscous_nominal']:>10.4g}"
        )
    lines += ["", "pressure sensor offsets (identified as one constant force per actuator, o1 A1 - o2 A2):",
              f"{'actuator':<18}{'force':>11}{'std':>9}{'nominal':>9}{'as p1 Pa':>11}{'rest friction':>15}"]
    for o in data["sensor_offsets"]:
        lines.append(
            f"{o['actuator']:<18}{o['force_offset']:>11.4g}{o['force_offset_std']:>9.2g}{0.0:>9.3g}"
            f"{o['p1_offset_pa']:>11.4g}{o['rest_friction']:>15.4g}"
        )
    col = data.get("oil_columns")
    if col is not None:
        lines += ["", f"oil columns: effective bulk modulus {col['modulus_pa']:.4g} Pa (nominal {col['modulus_nominal_pa']:.4g}"
                  f"{'' if col['identified'] else ', kept: nothing usable'})",
                  f"{'actuator':<18}{'modulus Pa':>12}{'std':>10}{'k_h':>12}{'r2':>6}{'omega':>8}{'C_zz share':>11}"
                  f"{'delay s':>9}  note"]
        for m in col["actuators"]:
            mod = "-" if m["modulus_pa"] is None else f"{m['modulus_pa']:.4g}"
            sd = "-" if m["modulus_std_pa"] is None else f"{m['modulus_std_pa']:.2g}"
            om = "-" if m["omega_rad_s"] is None else f"{m['omega_rad_s']:.3g}"
            kh = "-" if m["stiffness"] is None else f"{m['stiffness']:.4g}"
            r2 = "-" if m["r2"] is None else f"{m['r2']:.3f}"
            dl = "-" if m["response_delay_s"] is None else f"{m['response_delay_s']:.3f}"
            lines.append(f"{m['actuator']:<18}{mod:>12}{sd:>10}{kh:>12}{r2:>6}{om:>8}{m['weight']:>11.3f}{dl:>9}  {m['note']}")
        lines.append("model column modes (rad/s): " + ", ".join(f"{w:.3g}" for w in col["model_omega_rad_s"]))
        if col["response_delay_s"] is not None:
            lines.append(f"response delay (command path, valve opening and sensors; median): {col['response_delay_s']:.3f} s")
    ident = data["identification"]
    lines += ["", f"identification: {ident['rows']} rows, condition number {ident['condition_number']:.4g}"]
    return "\n".join(lines)


def write_outputs(result: CommissionResult, out: str | Path) -> dict[str, Path]:
    """Write ``<boom>_commissioned.urdf`` (with the files it names relative to itself, and the
    identification's ``<boom>_friction.toml``), ``commission.json`` and ``commission.txt`` into ``out``."""
    folder = Path(out)
    ident = result.identification
    written = write_results(result.calibrated_valves, ident.bodies, ident.friction, folder)
    data = report_data(result)
    paths = {
        "urdf": folder / f"{result.nominal.name}_commissioned.urdf",
        "friction": written["friction"],
        "json": folder / "commission.json",
        "text": folder / "commission.txt",
    }
    os.replace(written["urdf"], paths["urdf"])
    paths["json"].write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    paths["text"].write_text(report_text(data) + "\n", encoding="utf-8")
    return paths

"""Chain booms of 4 to 10 joints for the benchmarks' growth with the degrees of freedom.

A slew about Z, then ``n - 1`` parallel pitch joints (the last one carries the hammer), every
joint driven by a rotary motor (stroke = gear x angle: the stroke map stays exact and cheap, so
the growth measured is that of the kinematics and the QP). The reach is the same for every n
(the arm's 3.8 m split evenly), so the tasks stay comparable.
"""

from __future__ import annotations

import math
from pathlib import Path

import breaker
from breaker.model import Boom

_MOTOR = """
  <breaker:actuator name="{joint}_motor" kind="motor" joint="{joint}">
    <breaker:motor displacement="1.0e-4" gear_ratio="80"/>
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.16" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="2.0e-3" leakage="1e-13"/>
    <breaker:friction coulomb="10" static="15" stribeck_velocity="1.0" viscous="0.3"/>
  </breaker:actuator>"""

_LINK = """
  <link name="{name}">
    <inertial>
      <origin xyz="{cx} {cy} 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="30" iyy="30" izz="30" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>"""

_JOINT = """
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{xyz}" rpy="{rpy}"/>
    <axis xyz="0 0 1"/>
    <limit lower="{lo}" upper="{hi}" velocity="0.4" effort="100000"/>
  </joint>"""


def chain_urdf(n: int) -> str:
    """URDF text of a chain boom with ``n`` joints (4 <= n <= 10)."""
    if not 4 <= n <= 10:
        raise ValueError(f"n = {n}: 4 to 10 joints")
    arm = n - 2  # pitch joints before the hammer's
    length = 3.8 / arm
    parts = ['<?xml version="1.0"?>', f'<robot name="chain{n}" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">']
    parts.append('  <link name="base"/>')
    parts.append(_LINK.format(name="turret", cx=0, cy=0, mass=450))
    parts.append(_JOINT.format(name="slew", parent="base", child="turret", xyz="0 0 0", rpy="0 0 0", lo=-2.6, hi=2.6))
    parent = "turret"
    names = []
    for k in range(arm):
        name = "lift" if k == 0 else f"pitch{k}"
        link = f"link{k}"
        xyz, rpy = ("-0.25 0 0.9", f"{math.pi / 2} 0 0") if k == 0 else (f"{length} 0 0", "0 0 0")
        lo, hi = (0.3, 1.7) if k == 0 else (-2.2 / arm * 2, 0.3)
        parts.append(_LINK.format(name=link, cx=0.5 * length, cy=0, mass=round(700 / arm)))
        parts.append(_JOINT.format(name=name, parent=parent, child=link, xyz=xyz, rpy=rpy, lo=lo, hi=hi))
        names.append(name)
        parent = link
    parts.append(_LINK.format(name="hammer", cx=0.3, cy=0.5, mass=900))
    parts.append(_JOINT.format(name="breaker", parent=parent, child="hammer", xyz=f"{length} 0 0", rpy="0 0 0", lo=-3.4, hi=-0.8))
    parts.append("""
  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0.2 1.5 0" rpy="-1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool_tip"/>
  <breaker:tool link="tool_tip" axis="1 0 0"/>""")
    for joint in ["slew", *names, "breaker"]:
        parts.append(_MOTOR.format(joint=joint))
    parts.append("""
  <breaker:hydraulics supply_pressure="20.0e6" tank_pressure="2.0e5" relief_pressure="22.0e6"
                      pump_flow="1.3333e-3" bulk_modulus="1.0e9"/>
  <breaker:hammer blow_frequency="10" percussive_force="4000" min_feed_force="10000"/>
</robot>""")
    return "\n".join(parts)


def chain_boom(n: int, folder: Path) -> tuple[Boom, Path]:
    """The chain boom of ``n`` joints and its URDF file written in ``folder`` (for pink)."""
    path = folder / f"chain{n}.urdf"
    path.write_text(chain_urdf(n))
    return breaker.load_boom(path), path

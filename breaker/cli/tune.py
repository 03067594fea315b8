"""``breaker tune B [--write]``: design a boom's position-loop gains from its URDF, with margins."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from breaker.cli.demo import THESIS_TARGETS
from breaker.cli.run import boom_and_site
from breaker.control.feed import design_feed
from breaker.control.filtered_p import THESIS_GAIN, THESIS_TAU
from breaker.control.gain_design import DesignRules, GainDesign, design_gains
from breaker.control.impedance import TargetImpedance
from breaker.control.impedance_design import ImpedanceRules, coupled_damping, design_impedance
from breaker.control.sequence import PoseSolver
from breaker.control.sequence.assembly import SequenceParts, assemble
from breaker.control.sequence.config import SequenceConfig
from breaker.control.stability import break_release
from breaker.errors import BreakerError, ModelError
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import DEFAULT_BOOM, Boom, boom_names, urdf_path
from breaker.model.site import Site
from breaker.runs.report import REPORT_TARGETS

NAME = "tune"
HELP = "design the position-loop gains and filter of a boom from its URDF; print them with margins; --write puts them in the URDF"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker tune``."""
    parser.add_argument("boom", nargs="?", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", metavar="FILE", help="site TOML for the impedance check; the shipped site by default")
    parser.add_argument("--write", action="store_true", help="write the gains into the URDF's <breaker:position_control>")
    parser.add_argument(
        "--impedance", choices=("configured", "designed"), default="configured",
        help="which Z impedance --write puts in <breaker:impedance>: the sequence's configured one (default) "
        "or the damping-ratio design (SequenceConfig.impedance_design)",
    )
    parser.add_argument("--gain-margin", type=float, default=DesignRules.gain_margin, help="required gain margin (1)")
    parser.add_argument("--phase-margin", type=float, default=DesignRules.phase_margin_deg, help="required phase margin (deg)")


def write_gains(path: Path, design: GainDesign) -> str:
    """The URDF text at ``path`` with each actuator's ``<breaker:position_control>`` set.

    Raises:
        ModelError: An actuator element is not found in the text.
    """
    text = path.read_text()
    for ch in design.channels:
        m = re.search(rf'<breaker:actuator\s+name="{re.escape(ch.actuator)}"[^>]*>(.*?)</breaker:actuator>', text, re.S)
        if m is None:
            raise ModelError(f"actuator '{ch.actuator}'", str(path), "no <breaker:actuator> element to write into")
        body = m.group(1)
        line = f'<breaker:position_control gain="{ch.gain:g}" tau="{ch.tau:g}"/>'
        if "<breaker:position_control" in body:
            new = re.sub(r"<breaker:position_control[^>]*/>", line, body)
        else:
            indent = re.search(r"\n([ \t]*)<breaker:", body)
            pad = indent.group(1) if indent else "    "
            tail = body[len(body.rstrip()) :]
            new = (
                body.rstrip()
                + f"\n{pad}<!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->"
                + f"\n{pad}{line}"
                + tail
            )
        text = text[: m.start(1)] + new + text[m.end(1) :]
    return text


def write_impedance(text: str, impedance: TargetImpedance, axis: str = "z") -> str:
    """``text`` (a URDF) with its ``<breaker:impedance axis=...>`` set to ``impedance`` (full
    precision: the controller reads back exactly what it would design), added before
    ``</robot>`` when absent."""
    line = (
        f'<breaker:impedance axis="{axis}" mass="{impedance.mass!r}" damping="{impedance.damping!r}" '
        f'stiffness="{impedance.stiffness!r}"/>'
    )
    pattern = rf'<breaker:impedance\s+axis="{axis}"[^>]*/>'
    if re.search(pattern, text):
        return re.sub(pattern, line, text, count=1)
    end = text.rindex("</robot>")
    comment = "<!-- designed by `breaker tune`: the Z admittance against this boom's Z loop and oil columns -->"
    return text[:end] + f"  {comment}\n  {line}\n" + text[end:]


def release_line(boom: Boom, site: Site, ik: PoseSolver) -> str:
    """The undamped break release at the site's feed force on the demo's cells: the tool's largest
    swing (all three axes) and when, against the max Cartesian error target (``!`` beyond it)."""
    bound = REPORT_TARGETS["max_cartesian_error_m"][1]
    limit = float(bound) if isinstance(bound, float) else 0.05
    cells = []
    poses: dict[int, np.ndarray] = {}
    for cell in THESIS_TARGETS:
        if cell not in site.cell_numbers():
            continue
        x, y = site.cell_center(cell)
        try:
            q = ik.solve(np.array([x, y, site.rock_top_z_m]), VERTICAL_PITCH, float(site.standby_q[0]), True)
        except BreakerError:
            cells.append(f"{cell} unreachable")
            continue
        poses[cell] = q
        r = break_release(boom, q, site.feed_force_n)
        cells.append(f"{cell} {100 * r.swing_m:.2f}{'!' if r.swing_m > limit else ''} cm at {1e3 * r.swing_s:.0f} ms")
    line = (
        f"break release at the feed force {site.feed_force_n / 1e3:g} kN, undamped oil columns: tool swing "
        + "; ".join(cells) + f" (max Cartesian error target {100 * limit:g} cm; ! beyond it)"
    )
    if not poses:
        return line
    d = design_feed(boom, poses, site.feed_force_n, limit)
    minimum = boom.hydraulics.hammer.min_feed_force
    if d.limited_by is None:
        return line + f"\nfeed force {site.feed_force_n / 1e3:g} kN: its release stays within {100 * limit:g} cm on these cells"
    why = "; below the hammer's minimum, so that minimum (the bound is not met)" if d.below_minimum else ""
    return line + (f"\ndesigned feed force {d.feed_n / 1e3:.1f} kN (the site asks {site.feed_force_n / 1e3:g} kN): the largest "
                   f"whose release stays within {100 * limit:g} cm, set by cell {d.limited_by}; hammer minimum "
                   f"{minimum / 1e3:g} kN{why}")


def impedance_lines(parts: SequenceParts, cfg: SequenceConfig) -> str:
    """The Z impedance's coupled poles over the rock's stiffness range, as configured and as
    :func:`design_impedance` would set it (``SequenceConfig.impedance_design``)."""
    z, il = parts.impedance_z, parts.inner_loop
    rules = ImpedanceRules()
    rock = cfg.environment_stiffness * np.geomspace(*rules.stiffness_range, rules.samples)
    zeta, decay = coupled_damping(z, il, rock, cfg.environment_damping)
    lines = [
        f"impedance Z: position loop along Z K_z {il.gain:.3f} 1/s (tau {il.tau:.4f} s, force low-pass {1e3 * il.force_lag:.0f} ms), "
        f"oil columns {il.compliance * 1e9:.2f} mm/MN at the grid centre; rock {rock[0]:.3g}..{rock[-1]:.3g} N/m"
    ]
    lines.append(
        f"  configured: m_d {z.mass:.4g} kg, b_d {z.damping:.4g} N s/m, k_d {z.stiffness:.4g} N/m -> coupled poles' "
        f"damping ratio >= {zeta:.2f}, slowest decay {decay:.3g} 1/s{' (UNSTABLE)' if decay <= 0.0 else ''}"
    )
    for label, r in (("designed", rules), ("designed, k_d raised", ImpedanceRules(raise_stiffness=True))):
        d = design_impedance(il, cfg.impedance_stiffness, cfg.environment_stiffness, cfg.dt, cfg.environment_damping, r)
        lines.append(
            f"  {label}: w {d.natural_frequency:.3g} rad/s, zeta {d.design_damping:.2f} -> m_d {d.impedance.mass:.4g} kg, "
            f"b_d {d.impedance.damping:.4g} N s/m, k_d {d.impedance.stiffness:.4g} N/m; damping ratio >= {d.damping_ratio:.2f} "
            f"(stiff-rock bound {d.bound:.2f}), slowest decay {d.slowest_decay:.3g} 1/s"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the design (and write it)."""
    rules = DesignRules(gain_margin=args.gain_margin, phase_margin_deg=args.phase_margin)
    boom, site = boom_and_site(args.boom, args.site)
    design = design_gains(boom, rules)
    print(
        f"boom {boom.name}: lowest hydraulic natural frequency {design.omega_h_min:.3f} rad/s "
        f"-> tau = {rules.filter_factor:g} / omega_h,min = {design.channels[0].tau:.4f} s; "
        f"K for gain margin >= {rules.gain_margin:g} and phase margin >= {rules.phase_margin_deg:g} deg "
        f"(loop delay {1.5 * rules.dt * 1e3:.0f} ms)"
    )
    head = ("actuator", "w_h,min", "m_refl", "zeta_h", "K 1/s", "tau s", "GM", "PM deg", "w_c", "v+ max", "v- max", "a max")
    print(f"{head[0]:>16}" + "".join(f"{h:>12}" for h in head[1:]))
    for ch in design.channels:
        print(
            f"{ch.actuator:>16}{ch.omega_h_min:12.2f}{ch.mass:12.4g}{ch.zeta_h:12.3f}{ch.gain:12.3f}{ch.tau:12.4f}"
            f"{ch.gain_margin:12.2f}{ch.phase_margin_deg:12.1f}{ch.crossover:12.2f}"
            f"{ch.speed_max[0]:12.3f}{ch.speed_max[1]:12.3f}{ch.accel_max:12.3g}"
        )
    print("(w in rad/s; stroke speeds m/s, motors rad/s of the shaft; m_refl kg or kg m^2 at the lowest-frequency posture)")
    if boom.name == DEFAULT_BOOM:
        ratio = ", ".join(
            f"K {c.gain:.3g} vs {k:g} ({c.gain / k:.2f}x), tau {c.tau:.4g} vs {t:g} ({100 * (c.tau / t - 1):+.0f} %)"
            for c, k, t in zip(design.channels, THESIS_GAIN, THESIS_TAU, strict=True)
        )
        print(f"thesis Table 4.1 (omega_h,min 8.976 rad/s measured): {ratio}")
    cfg = SequenceConfig(gains=design.gains, check_stability=False)
    parts = assemble(boom, site, cfg)
    print(impedance_lines(parts, cfg))
    print(release_line(boom, site, parts.ik))
    if args.write:
        path = Path(args.boom) if args.boom not in boom_names() else urdf_path(args.boom)
        text = write_gains(path, design)
        text = re.sub(r'\s*(<!-- designed by `breaker tune`: the Z admittance[^>]*-->\s*)?<breaker:impedance\s+axis="z"[^>]*/>', "", text)
        if args.impedance == "designed":
            z = design_impedance(
                parts.inner_loop, cfg.impedance_stiffness, cfg.environment_stiffness, cfg.dt, cfg.environment_damping, ImpedanceRules()
            ).impedance
        else:  # what the sequence assembles for this boom without the element
            z = assemble(Boom.from_xml(text), site, cfg).impedance_z
        text = write_impedance(text, z)
        Boom.from_xml(text)  # still a valid boom
        path.write_text(text)
        print(
            f"wrote <breaker:position_control> of {len(design.channels)} actuators and <breaker:impedance axis=\"z\"> "
            f"(m_d {z.mass:.4g} kg, b_d {z.damping:.4g} N s/m, k_d {z.stiffness:.4g} N/m) into {path}"
        )
    return 0



"""``breaker demo``: the main job (``make demo``): the thesis' five targets on the reference boom."""

from __future__ import annotations

import argparse
from typing import Any

from breaker.cli.run import boom_and_site
from breaker.model import DEFAULT_BOOM
from breaker.runs.report import REPORT_KEYS, REPORT_TARGETS, build_report, meets
from breaker.runs.scenario import run_target

NAME = "demo"
HELP = "run the rock-breaking sequence for targets 11, 35, 15, 31, 23 on the simulator; one row each"

#: The targets the thesis studies (Fig. 4.2).
THESIS_TARGETS = (11, 35, 15, 31, 23)

_COLUMNS = (
    ("max_cartesian_error_m", "dyn err m", "{:.3f}"),
    ("static_error_m", "static m", "{:.4f}"),
    ("approach_overshoot_m", "oversh m", "{:.4f}"),
    ("break_lunge_m", "lunge m", "{:.4f}"),
    ("max_tool_tilt_deg", "tilt deg", "{:.2f}"),
    ("contact_detection_delay_s", "detect s", "{:.3f}"),
    ("impact_speed_m_s", "impact m/s", "{:.3f}"),
    ("impact_peak_force_rel", "impact F", "{:.2f}"),
    ("contact_force_error_rel", "F err", "{:.3f}"),
    ("contact_force_overshoot_rel", "F over", "{:.3f}"),
    ("hammer_drift_m", "drift m", "{:.4f}"),
    ("force_estimate_error_rel", "F est", "{:.3f}"),
    ("false_contacts", "false c", "{}"),
    ("false_breaks", "false b", "{}"),
    ("grid_impacts", "grid", "{}"),
    ("blank_firing_s", "blank s", "{:.3f}"),
    ("completed", "done", "{}"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker demo``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the shipped site of the boom by default")
    parser.add_argument("--targets", type=int, nargs="+", default=list(THESIS_TARGETS), help="grid cells")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the rocks")
    parser.add_argument("--can", action="store_true", help="run over the virtual CAN bus (simulator as the boom's nodes)")


def _cell(key: str, fmt: str, value: Any) -> str:
    if value is None:
        return "-!" if meets(key, value) is False else "-"
    text = fmt.format(value)
    return text + ("!" if meets(key, value) is False else "")


def run(args: argparse.Namespace) -> int:
    """Run every target; print the table and which targets are missed."""
    boom, site = boom_and_site(args.boom, args.site)
    widths = [max(len(h), 8) for _, h, _ in _COLUMNS]
    head = f"{'target':>6}  {'outcome':<10}" + "".join(f"{h:>{w + 1}}" for (_, h, _), w in zip(_COLUMNS, widths, strict=True))
    print(f"boom {boom.name}, site {site.name}: sequence closed loop on the simulator (encoder quantisation, "
          "pressure noise and offsets, valve overlap, friction on)" + (", over the virtual CAN bus" if args.can else ""))
    print(head)
    ok = True
    missed: list[str] = []
    for target in args.targets:
        report = build_report(run_target(boom, site, target, seed=args.seed + target, can=args.can))
        row = f"{target:>6}  {report['outcome'] or '-':<10}" + "".join(
            f"{_cell(key, fmt, report[key]):>{w + 1}}" for (key, _, fmt), w in zip(_COLUMNS, widths, strict=True)
        )
        print(row, flush=True)
        for key in REPORT_KEYS:
            if meets(key, report[key]) is False:
                ok = False
                missed.append(f"{target}: {key} = {report[key]} ({REPORT_TARGETS[key][0]} {REPORT_TARGETS[key][1]})")
    targets = ", ".join(f"{k} {op} {v}" for k, (op, v, _) in REPORT_TARGETS.items() if op != "report")
    print(f"targets: {targets}")
    print("all targets met" if ok else "missed (marked !): " + "; ".join(missed))
    return 0 if ok else 1

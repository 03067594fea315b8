"""``breaker thesis-experiment --target 35``: the thesis' measured protocol on a plant URDF."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from breaker.model import DEFAULT_BOOM, load_boom
from breaker.model.site import default_site, load_site
from breaker.runs.thesis_experiment import (
    THESIS_FIGURES,
    format_table,
    load_plant,
    run_thesis_experiment,
)
from breaker.runs.thesis_plots import write_thesis_plots

NAME = "thesis-experiment"
HELP = (
    "the thesis' experiment (Table 4.1 filtered P, fixed times of flight, no impedance, no rock) "
    "on a plant; simulated figures beside the thesis'"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker thesis-experiment``."""
    parser.add_argument("--target", type=int, required=True, help="grid cell (the thesis shows 11, 35, 15, 31, 23)")
    parser.add_argument("--feedforward", action="store_true", help="add velocity feedforward (thesis Figs. 4.8-4.11)")
    parser.add_argument(
        "--plant", default="thesis_boom",
        help="the simulated boom: a plant name from urdf/plants/, a shipped boom name or a URDF path",
    )
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="the controller's model (shipped name or URDF path)")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the model's shipped site by default")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--report", metavar="FILE", help="write the figures as JSON here")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots in the layout of thesis Figs. 4.4-4.7")


def run(args: argparse.Namespace) -> int:
    """Run the protocol once and print the table."""
    model = load_boom(args.boom)
    plant = load_plant(args.plant)
    site = default_site(model.name) if args.site is None else load_site(args.site)
    site.check_boom(model)
    result = run_thesis_experiment(model, plant, site, args.target, feedforward=args.feedforward, seed=args.seed)
    print(f"thesis protocol on plant {plant.name} (controller model {model.name}), target {args.target}, "
          f"{'P + velocity feedforward' if args.feedforward else 'filtered P'}")
    print(format_table([result]))
    if args.report:
        report = {"target": args.target, "feedforward": args.feedforward, "plant": plant.name, "model": model.name,
                  "simulated": result.figures, "thesis": THESIS_FIGURES}
        out = Path(args.report)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report, indent=2) + "\n")
    if args.plot:
        for path in write_thesis_plots(result, args.plot):
            print(f"wrote {path}")
    return 0

"""``breaker campaign``: a Monte-Carlo validation campaign on a Dask cluster.

Writes into ``--out``: ``runs.csv`` (one row per run: drawn parameters, every metric, outcome,
seed), ``summary.json`` and ``metrics.png`` / ``failures.png``. The table and the summary are
rewritten as runs finish, so Ctrl-C (or a crash) leaves a valid partial result.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

from breaker.cli.run import boom_and_site, format_report
from breaker.errors import InvalidParameter
from breaker.model import DEFAULT_BOOM

NAME = "campaign"
HELP = "Monte-Carlo validation: N closed-loop runs on plants and scenarios drawn from an envelope (Dask)"

#: Rewrite the table and the summary after the first run and then after this many more.
CHECKPOINT_RUNS = 10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker campaign``."""
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path (the controller's model)")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the shipped site of the boom by default")
    parser.add_argument("--spec", metavar="SPEC.toml", help="uncertainty envelope; campaigns/default.toml by default")
    parser.add_argument("--runs", type=int, default=200, help="number of runs")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed (run i draws from (seed, i))")
    parser.add_argument("--out", metavar="DIR", default="campaign", help="output folder")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="existing Dask scheduler, tcp://host:port")
    parser.add_argument("--workers", type=int, help="local cluster worker processes (default: one per core; 0: serial)")
    parser.add_argument("--only", type=int, metavar="INDEX", help="run only this run index, serially (reproduce one row)")
    parser.add_argument("--max-time", type=float, default=400.0, help="simulated time limit per run (s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--commission", action="store_true",
                        help="commission each drawn plant first (`breaker commission`); the controller gets the calibrated URDF")


def _reproduce(args: argparse.Namespace) -> str:
    parts = ["breaker", "campaign", "--boom", args.boom]
    if args.site:
        parts += ["--site", args.site]
    if args.spec:
        parts += ["--spec", args.spec]
    if args.commission:
        parts += ["--commission"]
    parts += ["--seed", str(args.seed), "--max-time", f"{args.max_time:g}", "--only", "{index}",
              "--out", str(Path(args.out) / "run_{index}")]
    return " ".join(shlex.quote(p) if "{" not in p else p for p in parts)


def _targets(envelope: Any, boom: Any, site: Any) -> list[int]:
    from breaker.control.sequence import BreakingSequence

    seq = BreakingSequence(boom, site, record=False)
    reach = seq.reachability()
    if envelope.targets == "reachable":
        return [c for c, why in sorted(reach.items()) if why is None]
    for cell in envelope.targets:
        if cell not in reach:
            raise InvalidParameter("scenario.targets", cell, f"a cell of the site ({min(reach)}..{max(reach)})")
        if reach[cell] is not None:
            raise InvalidParameter("scenario.targets", cell, f"a reachable cell ({reach[cell]})")
    return list(envelope.targets)


def run(args: argparse.Namespace) -> int:
    """Run the campaign and write the folder; exit 0 when every run completed, 130 on Ctrl-C."""
    from breaker.runs.campaign import columns_for, make_tasks, run_campaign, run_one
    from breaker.runs.campaign_report import summarise, write_plots, write_summary, write_table
    from breaker.runs.envelope import load_spec

    if args.runs < 1:
        raise InvalidParameter("--runs", args.runs, "at least 1")
    if args.workers is not None and args.workers < 0:
        raise InvalidParameter("--workers", args.workers, "0 (serial) or more")
    envelope = load_spec(args.spec)
    boom, site = boom_and_site(args.boom, args.site)
    targets = _targets(envelope, boom, site)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    xml = boom.description.xml
    if args.only is not None:
        task = make_tasks(xml, site, envelope, targets, 1, args.seed, args.max_time, indices=[args.only], commission=args.commission)[0]
        columns = columns_for(task)
        row = run_one(task)
        write_table([row], columns, out / "runs.csv")
        print(_row_text(row))
        return 0 if row.get("completed") is True else 1
    tasks = make_tasks(xml, site, envelope, targets, args.runs, args.seed, args.max_time, commission=args.commission)
    columns = columns_for(tasks[0])
    reproduce = _reproduce(args)
    extra: dict[str, Any] = {
        "boom": boom.name, "site": site.name, "spec": envelope.source, "seed": args.seed, "runs_requested": args.runs,
        "commission": args.commission,
    }

    def checkpoint(rows: list[dict[str, Any]]) -> None:
        if len(rows) == 1 or len(rows) % CHECKPOINT_RUNS == 0:
            done = sorted(rows, key=lambda r: int(r["index"]))
            write_table(done, columns, out / "runs.csv")
            write_summary(summarise(done, columns, reproduce=reproduce, extra={**extra, "partial": True}), out / "summary.json")

    result = run_campaign(tasks, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet, on_row=checkpoint)
    rows = result.rows
    write_table(rows, columns, out / "runs.csv")
    minutes = result.wall_s / 60.0
    extra.update({
        "partial": result.interrupted, "engine": result.engine, "wall_s": result.wall_s,
        "runs_per_minute": len(rows) / minutes if minutes > 0 else None,
    })
    summary = summarise(rows, columns, reproduce=reproduce, extra=extra)
    write_summary(summary, out / "summary.json")
    if rows:
        write_plots(rows, summary, out)
    print(_summary_text(summary, out))
    if result.interrupted:
        print(f"breaker campaign: interrupted after {len(rows)} of {args.runs} runs (partial result in {out})", file=sys.stderr)
        return 130
    return 0 if summary["completed_rate"] == 1.0 else 1


def _row_text(row: dict[str, Any]) -> str:
    if row.get("error"):
        return f"run {row['index']}: error: {row['error']}"
    report = {k: v for k, v in row.items()}
    report.setdefault("reason", "")
    report["faults"] = [f for f in str(row.get("faults") or "").split("; ") if f]
    report["boom"] = "plant drawn from the envelope"
    return format_report(report)


def _summary_text(summary: dict[str, Any], out: Path) -> str:
    lines = [
        f"{summary['runs']} runs ({summary.get('engine')}, {summary.get('runs_per_minute') or 0:.1f} runs/min): "
        f"completed {summary['completed_rate']:.1%}, all targets met {summary['meets_all_targets_rate']:.1%}, "
        f"errors {summary['errors']}, false breaks {summary['false_breaks']}, false contacts {summary['false_contacts']}, "
        f"grid impacts {summary['grid_impacts']}, slips {summary.get('slips', 0)} in {summary.get('runs_with_slips', 0)} runs",
        f"  {'metric':<30}{'p50':>10}{'p95':>10}{'max':>10}  {'target':<12}within",
    ]
    if summary.get("reachable_runs") is not None:
        rate = summary.get("completed_rate_reachable")
        lines.insert(1, (
            f"  rock reachable in {summary['reachable_runs']} runs (truth), completed among them "
            f"{'-' if rate is None else f'{rate:.1%}'}; the others ended {summary.get('unreachable_outcomes')}"
            " (their correct outcome: no_contact)"
        ))
    for key, m in summary["metrics"].items():
        def f(v: float | None) -> str:
            return "-" if v is None else f"{v:.4g}"

        lines.append(f"  {key:<30}{f(m['p50']):>10}{f(m['p95']):>10}{f(m['max']):>10}  {m['target']:<12}{m['within_target']:.0%}")
    top = summary["correlations"].get("not_completed", [])
    if top:
        lines.append("  not completed vs " + ", ".join(f"{e['parameter']} (rho {e['rho']:+.2f})" for e in top))
    lines.append(f"  table, summary and plots in {out}")
    return "\n".join(lines)

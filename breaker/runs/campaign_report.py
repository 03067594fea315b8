"""What a campaign leaves in its folder: the run table (CSV), ``summary.json`` and plots.

Summary: ``runs`` (rows in the table), ``errors`` (runs that raised), ``completed_rate`` (share
of rows with ``completed``), ``false_breaks``, ``false_contacts``, ``grid_impacts`` (sums over
the runs), ``reachable_runs`` / ``completed_rate_reachable`` / ``unreachable_outcomes`` (from
the truth column ``truth.reachable``: whether the rock can be met at all), per metric ``p50``, ``p95``, ``max`` (of the absolute value for ``abs<=`` targets;
missing values left out and counted in ``missing``) and ``within_target`` (share of all rows
that meet it: a missing value does not), the worst runs with the command reproducing each alone,
and the Spearman rank correlation of every drawn parameter with each failure (not completed,
and each target missed) over the rows without error.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from breaker.runs.report import REPORT_TARGETS, TARGET_KEYS, meets

#: How many worst runs the summary lists, and how many parameters per failure.
WORST = 10
TOP_PARAMETERS = 5


def _text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def write_table(rows: Sequence[dict[str, Any]], columns: Sequence[str], path: str | Path) -> Path:
    """Write the run table as CSV (floats as their exact shortest text, missing values empty)."""
    out = Path(path)
    tmp = out.with_suffix(".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_text(row.get(c)) for c in columns])
    tmp.replace(out)  # a reader never sees a half-written table
    return out


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size, dtype=float)
    # ties: the mean rank of the tied values
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=ranks)
    return np.asarray(sums[inverse] / counts[inverse])


def spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    """Spearman's rank correlation of ``x`` and ``y``; None if either is constant."""
    if x.size < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return None
    rx, ry = _ranks(x), _ranks(y)
    rx -= rx.mean()
    ry -= ry.mean()
    return float(np.dot(rx, ry) / math.sqrt(float(np.dot(rx, rx) * np.dot(ry, ry))))


def parameter_columns(columns: Sequence[str]) -> list[str]:
    """The drawn parameters among the table's columns (the target cell included)."""
    return [c for c in columns if c.split(".")[0] in ("plant", "sensors", "rock")] + ["target"]


def failures(rows: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Per failure kind, 1 where a run shows it: ``not_completed`` and ``missed:<key>``."""
    out = {"not_completed": np.array([0.0 if r.get("completed") is True else 1.0 for r in rows])}
    for key in TARGET_KEYS:
        out[f"missed:{key}"] = np.array([0.0 if meets(key, r.get(key)) is True else 1.0 for r in rows])
    return out


def correlations(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> dict[str, list[dict[str, Any]]]:
    """Per failure kind, the drawn parameters most rank-correlated with it (largest |rho| first)."""
    ok = [r for r in rows if not r.get("error")]
    params = parameter_columns(columns)
    out: dict[str, list[dict[str, Any]]] = {}
    for kind, fail in failures(ok).items():
        found: list[dict[str, Any]] = []
        for p in params:
            x = np.array([float(r[p]) if isinstance(r.get(p), int | float) else math.nan for r in ok])
            good = np.isfinite(x)
            rho = spearman(x[good], fail[good]) if good.sum() >= 3 else None
            if rho is not None and math.isfinite(rho):
                found.append({"parameter": p, "rho": rho})
        found.sort(key=lambda e: -abs(e["rho"]))
        if found:
            out[kind] = found[:TOP_PARAMETERS]
    return out


def reachable_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The completion among the runs whose rock the sequence can meet (``truth.reachable``, see
    :func:`breaker.runs.campaign.reachable`), and the outcomes of the others (correct:
    ``no_contact``). Empty for rows without the column (older tables)."""
    marked = [r for r in rows if isinstance(r.get("truth.reachable"), int | float)]
    if not marked:
        return {}
    ok = [r for r in marked if r["truth.reachable"] >= 0.5]
    out = [r for r in marked if r["truth.reachable"] < 0.5]
    return {
        "reachable_runs": len(ok),
        "completed_rate_reachable": (sum(1 for r in ok if r.get("completed") is True) / len(ok)) if ok else None,
        "unreachable_outcomes": {
            str(k): sum(1 for r in out if r.get("outcome") == k) for k in sorted({str(r.get("outcome")) for r in out})
        },
    }


def metric_stats(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per metric with a target: p50, p95, max, missing and within_target (share of all rows)."""
    out = {}
    n = max(len(rows), 1)
    for key in TARGET_KEYS:
        op, target, _ = REPORT_TARGETS[key]
        vals = []
        for r in rows:
            v = r.get(key)
            if isinstance(v, bool):
                vals.append(float(v))
            elif isinstance(v, int | float) and math.isfinite(v):
                vals.append(abs(float(v)) if op == "abs<=" else float(v))
        a = np.array(vals)
        within = sum(1 for r in rows if meets(key, r.get(key)) is True)
        out[key] = {
            "target": f"{op} {target}",
            "p50": float(np.percentile(a, 50)) if a.size else None,
            "p95": float(np.percentile(a, 95)) if a.size else None,
            "max": float(a.max()) if a.size else None,
            "missing": len(rows) - int(a.size),
            "within_target": within / n,
        }
    return out


def _missed(row: dict[str, Any]) -> list[str]:
    return [k for k in TARGET_KEYS if meets(k, row.get(k)) is not True]


def summarise(
    rows: Sequence[dict[str, Any]], columns: Sequence[str], *, reproduce: str, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The campaign summary (see the module docstring).

    Args:
        rows: The run table's rows.
        columns: Its columns.
        reproduce: The command reproducing one run alone, with ``{index}`` for the run index.
        extra: Further entries (seed, spec, engine, timing).
    """
    def total(key: str) -> int:
        return int(sum(int(r[key]) for r in rows if isinstance(r.get(key), int | float) and not isinstance(r.get(key), bool)))

    n = len(rows)
    worst = sorted(
        rows, key=lambda r: (0 if r.get("error") else 1, r.get("completed") is True, -len(_missed(r)), int(r["index"]))
    )[:WORST]
    summary: dict[str, Any] = {
        "runs": n,
        "errors": sum(1 for r in rows if r.get("error")),
        "completed_rate": (sum(1 for r in rows if r.get("completed") is True) / n) if n else None,
        **reachable_summary(rows),
        "meets_all_targets_rate": (sum(1 for r in rows if r.get("meets_targets") is True) / n) if n else None,
        "false_breaks": total("false_breaks"),
        "false_contacts": total("false_contacts"),
        "grid_impacts": total("grid_impacts"),
        "slips": total("slips"),
        "runs_with_slips": sum(1 for r in rows if isinstance(r.get("slips"), int | float) and r["slips"]),
        "outcomes": {str(k): sum(1 for r in rows if r.get("outcome") == k) for k in sorted({str(r.get("outcome")) for r in rows})},
        "metrics": metric_stats(rows),
        "worst_runs": [
            {
                "index": int(r["index"]), "target": r.get("target"), "outcome": r.get("outcome"),
                "error": r.get("error") or None, "missed": _missed(r), "command": reproduce.format(index=int(r["index"])),
            }
            for r in worst
        ],
        "correlations": correlations(rows, columns),
    }
    if extra:
        summary.update(extra)
    return summary


def write_summary(summary: dict[str, Any], path: str | Path) -> Path:
    """Write ``summary.json`` (atomically)."""
    out = Path(path)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    tmp.replace(out)
    return out


def write_plots(rows: Sequence[dict[str, Any]], summary: dict[str, Any], folder: str | Path) -> list[Path]:
    """``metrics.png`` (each metric's distribution against its target) and ``failures.png``
    (failure rate against the parameters most correlated with not completing or a missed target)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    files = []
    keys = [k for k in TARGET_KEYS if REPORT_TARGETS[k][0] != "=="]
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(keys) / cols), cols, figsize=(16, 3.0 * math.ceil(len(keys) / cols)))
    for ax, key in zip(np.ravel(axes), keys, strict=False):
        op, target, _ = REPORT_TARGETS[key]
        v = np.array([float(r[key]) for r in rows if isinstance(r.get(key), int | float) and not isinstance(r.get(key), bool)])
        if op == "abs<=":
            v = np.abs(v)
        if v.size:
            ax.hist(v, bins=30, color="tab:blue", alpha=0.8)
        ax.axvline(float(target), color="tab:red", ls="--", label=f"target {op} {target}")  # type: ignore[arg-type]
        ax.set_title(f"{key} ({summary['metrics'][key]['within_target']:.0%} within)", fontsize=9)
        ax.legend(fontsize=7)
    for ax in np.ravel(axes)[len(keys):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "metrics.png", dpi=90)
    plt.close(fig)
    files.append(out / "metrics.png")

    pairs: list[tuple[str, str]] = []
    for kind, found in summary["correlations"].items():
        for entry in found[:2]:
            if (kind, entry["parameter"]) not in pairs:
                pairs.append((kind, entry["parameter"]))
    pairs = pairs[:8] or [("not_completed", "target")]
    fails = failures(rows)
    fig, axes = plt.subplots(math.ceil(len(pairs) / 4), 4, figsize=(16, 3.2 * math.ceil(len(pairs) / 4)))
    for ax, (kind, p) in zip(np.ravel(axes), pairs, strict=False):
        x = np.array([float(r[p]) if isinstance(r.get(p), int | float) else math.nan for r in rows])
        good = np.isfinite(x)
        if good.sum() >= 2:
            edges = np.unique(np.quantile(x[good], np.linspace(0, 1, 7)))
            if edges.size >= 2:
                which = np.clip(np.searchsorted(edges, x[good], side="right") - 1, 0, edges.size - 2)
                rate = [float(np.mean(fails[kind][good][which == b])) if np.any(which == b) else 0.0 for b in range(edges.size - 1)]
                ax.bar(0.5 * (edges[:-1] + edges[1:]), rate, width=np.diff(edges) * 0.9, color="tab:orange")
        ax.set_ylim(0, 1)
        ax.set_title(f"{kind}", fontsize=8)
        ax.set_xlabel(p, fontsize=8)
        ax.set_ylabel("failure rate", fontsize=8)
    for ax in np.ravel(axes)[len(pairs):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "failures.png", dpi=90)
    plt.close(fig)
    files.append(out / "failures.png")
    return files

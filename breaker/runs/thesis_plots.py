"""Plots of a thesis-protocol run in the layout of thesis Figs. 4.4-4.7 (matplotlib PNG).

``tracking.png`` (Figs. 4.4, 4.6): one panel per joint, reference and actual, and the valve
control signals in the last panel; ``cartesian_error.png`` (Figs. 4.5, 4.7): the errors on X,
Y and Z and the Cartesian error ``Delta C`` of the tool tip.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from breaker.runs.thesis_experiment import ThesisRun


def write_thesis_plots(run: ThesisRun, folder: str | Path) -> list[Path]:
    """Write ``tracking.png`` and ``cartesian_error.png`` into ``folder``.

    Returns:
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    t = run.time
    n = run.q.shape[1]
    mode = "filtered P + velocity feedforward" if run.feedforward else "filtered P"
    title = f"target {run.target}, {mode}, plant {run.plant}"
    files = []

    fig, axes = plt.subplots(n + 1, 1, figsize=(9, 2.0 * (n + 1)), sharex=True)
    for i in range(n):
        ax = axes[i]
        ax.plot(t, run.q_ref[:, i], "--", label="reference")
        ax.plot(t, run.q[:, i], label="actual")
        ax.set_ylabel(f"theta{i + 1} (rad)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[0].set_title(f"tracking performance, {title}")
    for k in range(run.spool.shape[1]):
        axes[n].plot(t, run.spool[:, k], label=f"valve {k + 1}")
    axes[n].set_ylabel("valve signal")
    axes[n].legend(loc="best", ncol=run.spool.shape[1])
    axes[n].grid(True, alpha=0.3)
    axes[n].set_xlabel("time (s)")
    files.append(_save(fig, out / "tracking.png"))

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    e = run.x0 - run.x
    for i, name in enumerate("XYZ"):
        axes[i].plot(t, 100.0 * e[:, i])
        axes[i].set_ylabel(f"{name} error (cm)")
        axes[i].grid(True, alpha=0.3)
    axes[3].plot(t, 100.0 * np.linalg.norm(e, axis=1), "k")
    axes[3].set_ylabel("Delta C (cm)")
    axes[3].grid(True, alpha=0.3)
    axes[3].set_xlabel("time (s)")
    axes[0].set_title(f"Cartesian error, {title}")
    files.append(_save(fig, out / "cartesian_error.png"))
    return files


def _save(fig: object, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return path

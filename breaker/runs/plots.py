"""Plots of a run (matplotlib PNG), like thesis Figs. 4.4-4.11."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from breaker.runs.scenario import RunRecord


def write_plots(run: RunRecord, folder: str | Path) -> list[Path]:
    """Write joints.png, cartesian_error.png, force.png and hammer.png into ``folder``.

    Returns:
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    lg = run.sequence.log
    t = np.asarray(lg.time)
    idx = np.clip(np.searchsorted(run.time, t - 1e-9), 0, run.time.size - 1)
    q_true = run.q[idx]
    q_ref = np.asarray(lg.q_ref)
    x0 = np.asarray(lg.x0)[:, :3]
    x_true = run.tool_position[idx]
    files = []
    title = f"{run.boom.name}, target {run.target}"

    fig, axes = plt.subplots(run.boom.nq, 1, figsize=(9, 2.2 * run.boom.nq), sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, q_ref[:, i], "--", label="reference")
        ax.plot(t, q_true[:, i], label="actual")
        ax.set_ylabel(f"{run.boom.joint_names[i]} (rad)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="best")
    np.atleast_1d(axes)[0].set_title(f"joint tracking, {title}")
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    files.append(_save(fig, out / "joints.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    e = x0 - x_true
    for i, name in enumerate("XYZ"):
        ax.plot(t, e[:, i], label=f"{name} error")
    ax.plot(t, np.linalg.norm(e, axis=1), "k", label="Cartesian error")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("nominal - actual (m)")
    ax.set_title(f"Cartesian error, {title}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    files.append(_save(fig, out / "cartesian_error.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, run.tool_force_z[idx] / 1e3, label="true")
    ax.plot(t, np.asarray(lg.force)[:, 2] / 1e3, label="estimated (Eq. 3.3)")
    ax.plot(t, np.asarray(lg.force_ref) / 1e3, "--", label="reference")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("contact force Fz (kN)")
    ax.set_title(f"contact force, {title}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    files.append(_save(fig, out / "force.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 4), sharex=True)
    a1.step(t, np.asarray(lg.hammer, float), where="post", label="hammer command")
    a1.step(t, run.rock_contact[idx].astype(float) * 0.8, where="post", label="true rock contact (0.8)")
    a1.set_ylabel("on / off")
    a1.legend(loc="best")
    a1.set_title(f"hammer state, {title}")
    phases = list(dict.fromkeys(lg.phase))
    a2.step(t, [phases.index(p) for p in lg.phase], where="post")
    a2.set_yticks(range(len(phases)), phases)
    a2.set_xlabel("time (s)")
    files.append(_save(fig, out / "hammer.png"))
    return files


def _save(fig: object, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=100)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return path

"""The paper's Figs. 8 and 9 for the last run: joint angles over time, and the tool's 3D path (grey) with the
waypoints (red). PNG bytes from matplotlib's object API (no pyplot state: safe in the server's threads)."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rx200_learn.gui.motion import RunRecord

JOINTS = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _empty(text: str, size=(6.4, 1.0)) -> bytes:
    fig = Figure(figsize=size)
    fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=11, color="0.4")
    return _png(fig)


def joints_png(run: RunRecord | None) -> bytes:
    """Fig. 8: the five joint angles (deg) against time (s), the marks as dotted lines."""
    if run is None or len(run.t) < 2:
        return _empty("no run yet: Repeat, click to grab or run a task")
    t = np.asarray(run.t) - run.t[0]
    q = np.degrees(np.asarray(run.q))
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    for j, name in enumerate(JOINTS):
        ax.plot(t, q[:, j], label=name, lw=1.5)
    for label, tm, _ in run.marks:
        ax.axvline(tm - run.t[0], color="0.6", ls=":", lw=0.8)
        del label
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint angle (deg)")
    ax.set_title(f"joint angles: {run.name}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return _png(fig)


def path_png(run: RunRecord | None) -> bytes:
    """Fig. 9: the tool's path (mm) in 3D, grey, with the marks (waypoints, gripper events) in red."""
    if run is None or len(run.t) < 2:
        return _empty("no run yet", size=(5.0, 1.0))
    p = np.asarray(run.tool)
    fig = Figure(figsize=(5.0, 4.2))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=2, c="0.55", depthshade=False, label="trajectory")
    if run.marks:
        m = np.array([mk[2] for mk in run.marks])
        ax.scatter(m[:, 0], m[:, 1], m[:, 2], s=28, c="red", depthshade=False, label="waypoints")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title(f"tool path: {run.name}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return _png(fig)

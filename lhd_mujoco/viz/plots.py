"""Pictures people would rather look at: trajectories in the tunnel by stage of training,
coloured by who drove (the paper's Fig. 17)."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import mujoco
import numpy as np

from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import DRIVER_COLORS
from lhd_mujoco.studies.route_drive import wall_footprints


def _rgb(c: tuple[int, int, int]) -> tuple[float, float, float]:
    return tuple(v / 255 for v in c)


def trajectories_png(
    model: mujoco.MjModel,
    stages: dict[str, list[EpisodeLog]],
    out: Path,
    title: str = "",
    goal: np.ndarray | None = None,
    mid: np.ndarray | None = None,
) -> Path:
    """One panel per stage: the tunnel's walls and each episode's front-axle path, blue where
    the wall-follower drove and yellow where the agent did."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    walls = wall_footprints(model, data)
    n = max(1, len(stages))
    cols = min(n, 4)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.5 * cols, 4.5 * rows), squeeze=False)
    every = [p for logs in stages.values() for log in logs for p in log.path()]
    for ax, (name, logs) in zip(axes.flat, stages.items(), strict=False):
        for poly in walls:
            ax.fill(poly[:, 0], poly[:, 1], color="0.6", lw=0)
        for log in logs:
            pts = log.path()
            drivers = [s.driver for s in log.steps]
            for i in range(1, len(pts)):
                ax.plot(
                    pts[i - 1 : i + 1, 0],
                    pts[i - 1 : i + 1, 1],
                    color=_rgb(DRIVER_COLORS[drivers[i]]),
                    lw=1.6,
                    alpha=0.8,
                )
            if len(pts) and log.outcome.get("crashed"):
                ax.plot(*pts[-1], "x", color="red", ms=7)
        for point, marker in ((goal, "*"), (mid, "D")):
            if point is not None:
                ax.plot(point[0], point[1], marker, color="tab:green", ms=12)
        ax.set_title(name, fontsize=10)
        ax.set_aspect("equal")
        if every:
            pts = np.array(every)
            pad = 8.0
            ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
            ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    handles = [
        plt.Line2D([], [], color=_rgb(DRIVER_COLORS[k]), lw=2) for k in ("follower", "agent")
    ]
    fig.legend(handles, ["traditional control", "DQN"], loc="lower center", ncol=2)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, out)
    return out


def stages_of(
    logs: list[EpisodeLog], n_stages: int = 4, per_stage: int = 5
) -> dict[str, list[EpisodeLog]]:
    """Split a run's episodes into ``n_stages`` equal stretches; the last few of each."""
    if not logs:
        return {}
    bounds = np.linspace(0, len(logs), n_stages + 1).astype(int)
    out = {}
    for a, b in itertools.pairwise(bounds):
        if b > a:
            chunk = logs[a:b][-per_stage:]
            out[f"episodes {logs[a].episode}-{logs[b - 1].episode}"] = chunk
    return out

"""Pictures people would rather look at, all drawn here (matplotlib, imported only when a
picture is drawn): trajectories in the tunnel by stage of training coloured by who drove (the
paper's Fig. 17), training curves, a drive's path in the tunnel, and the tunnel's wall
footprints they are drawn over. Every picture is written atomically."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from lhd_mujoco import names as C
from lhd_mujoco.machine.scene import tunnel_geom_name
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import DRIVER_COLORS
from lhd_mujoco.util.atomic import atomic_path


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
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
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


def save_curve(rows: list[dict[str, Any]], path: Path, title: str) -> None:
    """Training curve: return per episode with a moving average, and who drove."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = np.array([int(r["episode"]) for r in rows])
    ret = np.array([float(r["return"]) for r in rows])
    success = np.array([float(r["success"]) for r in rows])
    agent = np.array([float(r["agent_steps"]) for r in rows])
    follower = np.array([float(r["follower_steps"]) for r in rows])
    w = max(1, min(20, len(ret) // 5 or 1))
    smooth = np.convolve(ret, np.ones(w) / w, mode="valid")
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(ep, ret, color="0.7", lw=0.8, label="episode return")
    axes[0].plot(ep[w - 1 :], smooth, color="tab:blue", lw=2, label=f"mean of {w}")
    axes[0].set_ylabel("return")
    axes[0].legend(loc="lower right")
    axes[0].set_title(title)
    axes[1].plot(ep[w - 1 :], np.convolve(success, np.ones(w) / w, mode="valid"), color="tab:green")
    axes[1].set_ylabel(f"success rate ({w} ep.)")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].stackplot(
        ep, follower, agent, labels=["traditional control", "DQN"], colors=["tab:blue", "gold"]
    )
    axes[2].set_ylabel("steps per episode")
    axes[2].set_xlabel("episode")
    axes[2].legend(loc="upper right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def save_path_png(report: Any, route_xy: np.ndarray, walls: list[np.ndarray], out: Path) -> None:
    """Top view of the tunnel walls, the planned route and the driven axle paths of a
    :class:`lhd_mujoco.studies.route_drive.DriveReport`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    for poly in walls:
        ax.fill(poly[:, 0], poly[:, 1], color="0.55", lw=0)
    ax.plot(route_xy[:, 0], route_xy[:, 1], "k--", lw=1, label="route")
    ax.plot(
        report.path_xy[:, 0], report.path_xy[:, 1], color="tab:orange", lw=2, label="front axle"
    )
    ax.plot(report.rear_xy[:, 0], report.rear_xy[:, 1], color="tab:blue", lw=1.5, label="rear axle")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"LHD drive: {report.progress:.0f} m in {report.sim_time:.0f} s, "
        f"{report.crash_steps} crash steps"
    )
    ax.legend(loc="best")
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)


def wall_footprints(model: mujoco.MjModel, data: mujoco.MjData) -> list[np.ndarray]:
    """xy outlines of the tunnel's wall boxes and hulls that reach below 2 m (the walls, not
    the roof), for top views."""
    out = []
    for g in range(model.ngeom):
        if not tunnel_geom_name(model, g).startswith(C.TUNNEL_WALL_PREFIX):
            continue
        rot, pos = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            hx, hy, hz = model.geom_size[g]
            corners = np.array(
                [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            )
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = model.geom_dataid[g]
            a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
            corners = model.mesh_vert[a : a + n]
        else:
            continue
        world = corners @ rot.T + pos
        if world[:, 2].min() > 2.0:
            continue
        pts = world[:, :2]
        if len(pts) >= 3:
            try:
                hull = ConvexHull(pts)
            except Exception:  # degenerate (flat) footprints
                continue
            out.append(pts[hull.vertices])
    return out

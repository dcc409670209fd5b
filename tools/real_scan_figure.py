#!/usr/bin/env python3
"""Plan view of an imported real scan with a scenario and a run on it (docs/real_scans.md):
the collision hulls at machine height, the route graph with its node ids, the obstacles left
standing (``floor.clutter``) and the stretches of traces removed (``floor.transients``), the
scenario's route, start and goal, and the front axle's path of a greedy evaluation episode
coloured by who drove.

    .venv/bin/python tools/real_scan_figure.py meshes/jinchuan_drift_0421 \\
        --scenario jinchuan_drift --run runs/tcb_dqn_jinchuan \\
        -o docs/figures/real_drift_scenario.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.patches import Rectangle
from scipy.spatial import cKDTree

from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.tunnel.topology import RouteGraph
from lhd_mujoco.util.atomic import atomic_path
from lhd_mujoco.util.mjgeom import world_triangles


def hull_points(mesh_dir: Path, graph: RouteGraph) -> np.ndarray:
    """Vertices of the wall hulls 0.6-2.4 m above the floor (the floor: the nearest centre
    line point's height)."""
    model = mujoco.MjModel.from_xml_path(str(mesh_dir / "tunnel.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    walls = np.array([g for g in range(model.ngeom) if model.geom(g).name.startswith("wall_")])
    verts, _ = world_triangles(model, data, walls)
    line = np.concatenate([e.polyline for e in graph.edges.values()])
    _, nearest = cKDTree(line[:, :2]).query(verts[:, :2])
    h = verts[:, 2] - line[nearest, 2]
    return verts[(h > 0.6) & (h < 2.4)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mesh_dir", type=Path)
    parser.add_argument("--scenario", required=True)
    parser.add_argument("--run", type=Path, help="a run folder with a greedy evaluation")
    parser.add_argument("--title", default="")
    parser.add_argument("-o", "--out", type=Path, required=True)
    args = parser.parse_args()

    manifest = json.loads((args.mesh_dir / "manifest.json").read_text())
    graph = RouteGraph.load(args.mesh_dir / "route.json")
    scenario = resolve_scenario(scenario_config(args.scenario))
    fig, ax = plt.subplots(figsize=(16, 9))
    pts = hull_points(args.mesh_dir, graph)
    ax.scatter(pts[:, 0], pts[:, 1], s=0.3, c="0.6", label="collision hulls 0.6-2.4 m above floor")
    for edge in graph.edges.values():
        ax.plot(edge.polyline[:, 0], edge.polyline[:, 1], color="0.3", lw=0.8)
    for nid, node in graph.nodes.items():
        ax.plot(*node.xyz[:2], "ks" if node.kind == "junction" else "ko", ms=5)
        ax.annotate(str(nid), node.xyz[:2], xytext=(4, 4), textcoords="offset points")
    for i, c in enumerate(manifest["floor"]["clutter"]):
        ax.plot(*c["xyz"][:2], "o", mfc="none", mec="tab:red", ms=10,
                label="obstacles left standing (floor.clutter)" if i == 0 else None)  # fmt: skip
    for i, t in enumerate(manifest["floor"].get("transients", {}).get("stretches", [])[:5]):
        (x, y), (w, h) = t["xy"], t["extent"]
        label = "traces removed (floor.transients)" if i == 0 else None
        box = Rectangle((x - w / 2, y - h / 2), w, h, fill=False, ls="--", ec="tab:purple")
        box.set_label(label)
        ax.add_patch(box)
    route = scenario.route.points
    ax.plot(route[:, 0], route[:, 1], color="tab:orange", lw=3, alpha=0.6, label="scenario route")
    ax.plot(*scenario.start[:2], "g^", ms=12, label="start")
    ax.plot(*scenario.goal[:2], "r*", ms=16, label="goal")
    if args.run is not None:
        log = EpisodeLog.load(args.run / "eval" / "episodes" / "episode_00000.json")
        path = log.path()
        drivers = [s.driver for s in log.steps]
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1.5)
        for who, colour in (("follower", "tab:blue"), ("agent", "tab:green")):
            sel = np.array([d == who for d in drivers])
            if sel.any():
                ax.plot(path[sel, 0], path[sel, 1], "o", color=colour, ms=5,
                        label=f"greedy episode: {who} drove (1 s steps)")  # fmt: skip
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(args.title or f"{args.mesh_dir.name}: {scenario.cfg.description}")
    ax.legend(loc="lower left", fontsize=8)
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()

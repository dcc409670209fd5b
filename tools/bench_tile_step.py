#!/usr/bin/env python3
"""Benchmark: where a physics step goes in a tile (``SimCfg.tiles``) of the real drift, and how
far the floor height field of a coarser cell (``mjcf.hfield_cell``) is from the floor model.

    .venv/bin/python tools/bench_tile_step.py [--tunnel LABEL=DIR ...] [--margin M ...]
    .venv/bin/python tools/bench_tile_step.py --hfield-error [--mine-map] [--cells 0.2 0.4 0.5]

Step costs: MuJoCo's timers, the machine driving slowly from the drift scenario's start, best of
3 runs of 400 steps, every model in the same run, against the box T-junction. ``--tunnel``
names imported folders, ``LABEL=DIR[@A,B,S]``: the machine starts S m along the route edge
A-B (default 4,7,7: the real drift's; the mine map's is 5,8,10; default tunnel: the real
drift's ``meshes/jinchuan_drift_0421``);
``--margin`` adds tiles of other ``tile_margin`` values.

``--hfield-error``: runs the import's load, clean and floor steps on the real scans (read in
place from ``../shared/data``), writes the floor as MuJoCo height fields of each cell and
measures, with MuJoCo's own ray against each height field (what the tyres collide with), the
floor height at 0.05 m spacing over the drivable footprint: each field's difference to the floor
model (``FloorModel.height_at``) and to the finest field.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, ScenarioCfg, SimCfg, from_dict
from lhd_mujoco.envs.scenario import resolve_scenario
from lhd_mujoco.envs.tiles import TileSet, auto_margin
from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.scene import Pose, build_scene
from lhd_mujoco.tunnel.procedural import t_junction

#: Steepest grade [rise/run] counted as drivable in the last column (a loader climbs ~1:7).
MAX_GRADE = 0.3
SCANS = {
    "real drift": "jinchuan_drift_0421/2025-04-21-11-04-46.pcd",
    "mine map": "jinchuan_mine_map/21_all_25_all.pcd",
}


#: MuJoCo timers printed (us per step).
TIMERS = ("POS_KINEMATICS", "COL_BROAD", "COL_NARROW", "POS_MAKE", "CONSTRAINT", "VELOCITY")


def bench(m: mujoco.MjModel) -> list[float]:
    """us per step, contacts per step, then the TIMERS in us per step."""
    d = mujoco.MjData(m)
    reset_actuator_state(m, d)
    mujoco.mj_forward(m, d)
    d.ctrl[m.actuator("drive").id] = 0.5
    mujoco.mj_step(m, d, nstep=100)
    for i in range(len(d.timer)):
        d.timer[i].duration = 0
    nc = 0
    t = time.perf_counter()
    for _ in range(400):
        mujoco.mj_step(m, d)
        nc += d.ncon
    w = (time.perf_counter() - t) / 400 * 1e6

    def timer(n: str) -> float:
        return d.timer[int(getattr(mujoco.mjtTimer, "mjTIMER_" + n))].duration / 400 * 1e6

    return [w, nc / 400, *(timer(n) for n in TIMERS)]


def step_costs(tunnels: list[tuple[str, str]], margins: list[float]) -> None:
    models = {}
    for name, where in tunnels:
        tun, _, start = where.partition("@")
        a, b, s0 = (start or "4,7,7").split(",")
        if not (paths.REPO_DIR / tun / "tunnel.xml").is_file():
            print(f"{tun}: not imported, skipped")
            continue
        sc = resolve_scenario(
            from_dict(
                ScenarioCfg,
                {
                    "tunnel": tun,
                    "start": {"xy": None, "along": [int(a), int(b)], "s": float(s0)},
                    "goal": {"xy": None, "along": [int(a), int(b)], "s": -3.0},
                },
                where="s",
            )
        )
        pose = sc.start_pose(LhdCfg())
        for margin in [auto_margin(LhdCfg(), SimCfg().tile_hysteresis), *margins]:
            ts = TileSet(tun, SimCfg(tile_margin=margin), None)
            w = ts.walls(ts.key((pose.x, pose.y)))
            models[f"{name} tile m{margin:g}"] = build_scene(tun, pose, keep_walls=w)
        models[name + " no hulls"] = build_scene(tun, pose, keep_walls=[])
    tj = t_junction()
    models["box"] = build_scene(tj, Pose(*tj.start))
    res = {k: [] for k in models}
    for _rep in range(3):
        for k, m in models.items():
            res[k].append(bench(m))
    names = " ".join(f"{n.lower().split('_')[-1][:10]:>10s}" for n in TIMERS)
    print(f"{'model':28s} {'ngeom':>5s} {'us/step':>7s} {'spread':>11s} {'ncon':>5s} {names}")
    for k, v in res.items():
        v = np.array(v)
        b = v[np.argmin(v[:, 0])]
        spread = f"{v[:, 0].min():.0f}-{v[:, 0].max():.0f}"
        timers = " ".join(f"{t:10.1f}" for t in b[2:])
        print(
            f"{k:28s} {models[k].ngeom:5d} {b[0]:7.1f} {spread:>11s} {b[1]:5.1f} {timers}",
            flush=True,
        )


def _floor_model(scan: str):
    """The import's load, clean and floor steps with the default parameters."""
    from lhd_mujoco.tunnel import floor as _floor
    from lhd_mujoco.tunnel import pointcloud as _pc
    from lhd_mujoco.tunnel.params import ImportParams

    p = ImportParams()
    sc = _pc.read_scan(paths.SHARED_DATA_DIR / scan, p.load)
    keep, _ = _pc.clean(sc.points, p.clean)
    (pts,) = _pc.downsample(sc.points[keep], p.clean.voxel)
    normals = _pc.estimate_normals(pts, p.clean.normal_radius, p.clean.normal_max_nn)
    return _floor.estimate_floor(pts, normals, p.floor, scan)


def _hfield_heights(floor, cell: float, xy: np.ndarray) -> np.ndarray:
    """The floor height MuJoCo's height field of ``cell`` has at ``xy`` (a ray straight down)."""
    from lhd_mujoco.tunnel.mjcf import height_field
    from lhd_mujoco.tunnel.params import MjcfParams

    hf, data = height_field(floor, MjcfParams(hfield_cell=cell))
    spec = mujoco.MjSpec()
    h = spec.add_hfield(name="floor", size=list(hf.size), nrow=hf.nrow, ncol=hf.ncol)
    h.userdata = data.ravel().tolist()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="floor", pos=list(hf.centre)
    )
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    top = hf.centre[2] + hf.size[2] + 1.0
    down = np.array([0.0, 0.0, -1.0])
    z = np.empty(len(xy))
    for i, (x, y) in enumerate(xy):
        dist = mujoco.mj_rayHfield(m, d, 0, np.array([x, y, top]), down)
        z[i] = top - dist if dist >= 0 else np.nan
    return z


def hfield_error(mine_map: bool, cells: list[float], spacing: float = 0.05) -> None:
    print(
        f"floor height field against the floor model (FloorModel.height_at) and against the "
        f"{cells[0]:g} m field, over the drivable footprint at {spacing:g} m spacing [m]"
    )
    print(
        f"{'tunnel':12s} {'cell':>5s} {'points':>8s} {'max |model|':>12s} {'p99':>7s} "
        f"{'max |finest|':>13s} {'p99':>7s} {'p99.99':>7s} {'max, grade<30%':>15s}"
    )
    for name, scan in SCANS.items():
        if name == "mine map" and not mine_map:
            continue
        if not (paths.SHARED_DATA_DIR / scan).is_file():
            print(f"{name}: {scan} missing, skipped")
            continue
        t0 = time.perf_counter()
        floor = _floor_model(scan)
        iy, ix = np.nonzero(floor.footprint)
        c = floor.raster.xy(iy, ix)
        k = round(floor.raster.cell / spacing)
        off = (np.arange(k) + 0.5) / k * floor.raster.cell - floor.raster.cell / 2
        ox, oy = np.meshgrid(off, off)
        xy = (c[:, None, :] + np.column_stack([ox.ravel(), oy.ravel()])[None]).reshape(-1, 2)
        truth = floor.height_at(xy)
        gy, gx = np.gradient(floor.height, floor.raster.cell)
        grade = floor.raster.sample(np.hypot(gx, gy), xy)
        drivable = grade < MAX_GRADE
        finest = None
        for cell in cells:
            z = _hfield_heights(floor, cell, xy)
            e = np.abs(z - truth)
            f = np.zeros_like(e) if finest is None else np.abs(z - finest)
            finest = z if finest is None else finest
            print(
                f"{name:12s} {cell:5.2f} {len(xy):8d} {np.nanmax(e):12.4f} "
                f"{np.nanpercentile(e, 99):7.4f} {np.nanmax(f):13.4f} "
                f"{np.nanpercentile(f, 99):7.4f} {np.nanpercentile(f, 99.99):7.4f} "
                f"{np.nanmax(e[drivable]):15.4f}",
                flush=True,
            )
        print(
            f"  ({name}: footprint {floor.area:.0f} m^2, {100 * drivable.mean():.1f} % of it "
            f"under a {100 * MAX_GRADE:.0f} % grade, {time.perf_counter() - t0:.0f} s)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--tunnel",
        action="append",
        default=[],
        metavar="LABEL=DIR",
        help="an imported drift folder (repeatable; default the real drift)",
    )
    parser.add_argument("--margin", type=float, action="append", default=[])
    parser.add_argument("--hfield-error", action="store_true", help="the height-field error")
    parser.add_argument("--mine-map", action="store_true", help="--hfield-error: the mine map too")
    parser.add_argument("--cells", type=float, nargs="+", default=[0.2, 0.4, 0.5])
    args = parser.parse_args()
    if args.hfield_error:
        hfield_error(args.mine_map, args.cells)
        return
    tunnels = [tuple(t.split("=", 1)) for t in args.tunnel] or [
        ("drift", "meshes/jinchuan_drift_0421")
    ]
    step_costs(tunnels, args.margin)


if __name__ == "__main__":
    main()

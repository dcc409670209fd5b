#!/usr/bin/env python3
"""Benchmark: where a physics step goes in a tile (``SimCfg.tiles``) of the real drift, with the
default import and with a coarse one (``meshes/drift_coarse``: decompose.tolerance 0.16,
mjcf.hfield_cell 0.4), against the box T-junction, all in one run (MuJoCo's timers; the machine
driving slowly from the scenario's start; best of 3 runs of 400 steps).

    .venv/bin/python tools/bench_tile_step.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, ScenarioCfg, SimCfg, from_dict
from lhd_mujoco.envs.scenario import resolve_scenario
from lhd_mujoco.envs.tiles import TileSet
from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.scene import Pose, build_scene
from lhd_mujoco.tunnel.procedural import t_junction

models = {}
for name, tun in [("drift", "meshes/2025-04-21-11-04-46"), ("drift_coarse", "meshes/drift_coarse")]:
    if not (paths.REPO_DIR / tun / "tunnel.xml").is_file():
        print(f"{tun}: not imported, skipped")
        continue
    sc = resolve_scenario(
        from_dict(
            ScenarioCfg,
            {
                "tunnel": tun,
                "start": {"xy": None, "along": [4, 7], "s": 7.0},
                "goal": {"xy": None, "along": [4, 7], "s": -3.0},
            },
            where="s",
        )
    )
    pose = sc.start_pose(LhdCfg())
    ts = TileSet(tun, SimCfg(), None)
    w = ts.walls(ts.key((pose.x, pose.y)))
    models[name + " tile"] = build_scene(tun, pose, keep_walls=w)
    models[name + " no hulls"] = build_scene(tun, pose, keep_walls=[])
tj = t_junction()
models["box"] = build_scene(tj, Pose(*tj.start))


def bench(m):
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

    def T(n):
        return d.timer[int(getattr(mujoco.mjtTimer, "mjTIMER_" + n))].duration / 400 * 1e6

    return w, nc / 400, T("COL_NARROW"), T("POS_KINEMATICS")


res = {k: [] for k in models}
for _rep in range(3):
    for k, m in models.items():
        res[k].append(bench(m))
for k, v in res.items():
    v = np.array(v)
    b = v[np.argmin(v[:, 0])]
    print(
        f"{k:22s} ngeom {models[k].ngeom:5d} best us/step {b[0]:6.1f} ncon {b[1]:4.1f} "
        f"narrow {b[2]:6.1f} kin {b[3]:6.1f}",
        flush=True,
    )

#!/usr/bin/env python3
"""Benchmark: physics steps per second and real-time factor of the LHD in the procedural
T-junction, with the radar evaluated every physics step (MuJoCo rangefinder sensors) and only at
the control rate (``Radar.cast``), each against a bare ``mj_step`` loop of the same model timed in
the same run.

    .venv/bin/python tools/bench_sim.py [--seconds 60] [--control-dt 0.1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import mujoco
import numpy as np

from lhd_mujoco.config import RadarCfg, SimCfg
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.radar import Radar
from lhd_mujoco.machine.scene import ContactClassifier, Pose, build_scene
from lhd_mujoco.tunnel.procedural import t_junction


def _fresh(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    reset_actuator_state(model, data)
    mujoco.mj_forward(model, data)
    return data


def bare_loop(model: mujoco.MjModel, sim_seconds: float) -> float:
    """Physics steps per second of a plain ``mj_step`` loop under a constant forward command."""
    data = _fresh(model)
    data.ctrl[model.actuator("drive").id] = 1.0
    n = round(sim_seconds / model.opt.timestep)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return n / (time.perf_counter() - t0)


def pipeline(
    model: mujoco.MjModel, sim_seconds: float, control_dt: float, radar_mode: str, seed: int = 0
) -> float:
    """Steps per second of the full control loop: drive plan + physics + radar + crash check."""
    data = _fresh(model)
    drive, radar, contacts = Drive(model), Radar(model, RadarCfg()), ContactClassifier(model)
    rng = np.random.default_rng(seed)
    n_ctrl = round(sim_seconds / control_dt)
    steps = 0
    t0 = time.perf_counter()
    for k in range(n_ctrl):
        # shuttle along the stem with a slalom so the radar sees changing walls
        forward = (k * control_dt) % 40.0 < 20.0
        cmd = DriveCommand(
            speed=1.5 if forward else -1.5, articulation=math.radians(rng.uniform(-8.0, 8.0))
        )
        steps += drive.run(model, data, cmd, control_dt)
        reading = radar.read_sensors(data) if radar_mode == "sensors" else radar.cast(model, data)
        del reading
        contacts.crashed(data)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    parser.add_argument("--control-dt", type=float, default=0.1, help="control period [s]")
    parser.add_argument("--repeats", type=int, default=3, help="best of N timings")
    args = parser.parse_args()

    tunnel = t_junction()
    pose = Pose(*tunnel.start)
    with_sensors = build_scene(tunnel, pose, sim=SimCfg(radar_sensors=True))
    without = build_scene(tunnel, pose, sim=SimCfg(radar_sensors=False))
    dt = without.opt.timestep

    def best(fn, *a) -> float:
        return max(fn(*a) for _ in range(args.repeats))

    rows = []
    bare_plain = best(bare_loop, without, args.seconds)
    bare_sens = best(bare_loop, with_sensors, args.seconds)
    every = best(pipeline, with_sensors, args.seconds, args.control_dt, "sensors")
    ctrl_rate = best(pipeline, without, args.seconds, args.control_dt, "cast")
    rows.append(("bare mj_step, no radar sensors", without, bare_plain, bare_plain))
    rows.append(("bare mj_step, radar sensors compiled", with_sensors, bare_sens, bare_sens))
    rows.append(("radar every physics step (sensors)", with_sensors, every, bare_sens))
    rows.append(
        (f"radar at control rate ({1 / args.control_dt:g} Hz cast)", without, ctrl_rate, bare_plain)
    )

    n_rays = Radar(without, RadarCfg()).n_rays
    print(
        f"LHD in the procedural T-junction: {without.ngeom} geoms, {n_rays} radar rays, "
        f"timestep {dt * 1e3:g} ms, {args.seconds:g} s simulated per run, best of {args.repeats}"
    )
    print(
        f"machine: {platform.machine()}, Python {platform.python_version()}, "
        f"MuJoCo {mujoco.__version__}"
    )
    print(
        f"{'configuration':48s} {'steps/s':>10s} {'RTF':>8s} {'vs bare (same model)':>21s} "
        f"{'vs bare (no radar)':>19s}"
    )
    for name, _model, sps, bare_same in rows:
        ratios = f"{sps / bare_same:21.2f} {sps / bare_plain:19.2f}"
        print(f"{name:48s} {sps:10.0f} {sps * dt:8.1f} {ratios}")
    print(f"control-rate radar is {ctrl_rate / every:.2f}x the every-step radar")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""What the route-conditioned TCB's decisions can reach: a scripted agent on every route of an
experiment's route set, each route once, without start noise.

    .venv/bin/python tools/route_oracle.py [--config tcb_dqn_routes] [KEY=VALUE ...]
    .venv/bin/python tools/route_oracle.py 'env.routes=["configs/routes/jinchuan_mine_map"]'

Where the agent has control it decides as a route-following controller would: the pure-pursuit
articulation towards the route 4 m ahead, rounded to the TCB actions (hold within 10 degrees,
else decrease / increase); the wall-follower and the hand-over are the experiment's. A route
this agent does not drive to the goal is one the learner cannot be asked to drive with these
actions, this hand-over and this follower. Prints the outcome of every route that fails and the
counts.
"""

from __future__ import annotations

import argparse
import collections
import math

import numpy as np

from lhd_mujoco.control.pursuit import PurePursuit
from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.util.polyline import Polyline

HOLD_WITHIN = math.radians(10.0)
DECREASE, INCREASE, HOLD = 0, 1, 2  # the tcb_route actions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="tcb_dqn_routes")
    ap.add_argument("overrides", nargs="*", help="experiment overrides (KEY=VALUE)")
    args = ap.parse_args()
    fixed = ["env.route_draw=cycle", "env.start_noise=0", "env.start_yaw_noise=0"]
    cfg = load_experiment(args.config, [*fixed, *args.overrides])
    if cfg.env.action_set != "tcb_route" or not cfg.env.routes:
        raise SystemExit(f"{args.config}: needs env.action_set = tcb_route and env.routes")
    env = make_env(cfg.env, cfg.algorithm)
    mix = env.unwrapped
    counts: collections.Counter[str] = collections.Counter()
    for seed in range(len(mix.routes)):  # cycle: route `seed`
        _, info = env.reset(seed=seed)
        lhd = inner(env)
        pursuit = PurePursuit(Polyline(lhd.scenario.route.points[:, :2]), lhd.cfg.lhd, 4.0)
        done = bool(info.get("episode_over", False))
        while not done:
            target = pursuit.articulation(lhd.front_axle(), lhd.handles.front_heading(lhd.data))
            error = target - lhd.handles.articulation_command(lhd.data)
            action = HOLD if abs(error) < HOLD_WITHIN else INCREASE if error > 0 else DECREASE
            _, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        outcome = "goal" if info.get("is_success") else "crash" if info["crashed"] else "time out"
        counts[outcome] += 1
        if outcome != "goal":
            xy = np.round(lhd.front_axle(), 1)
            print(f"{mix.route_name}: {outcome} at ({xy[0]}, {xy[1]})", flush=True)
    print(f"{sum(counts.values())} routes: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()

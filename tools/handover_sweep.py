#!/usr/bin/env python3
"""Which TCB hand-over leaves the network's second intersection passable, from where?

From a 3 x 3 grid of approaches 12 m down the network's decline (the front frame's hinge at
x = 39.4, 39.9, 40.4 m, heading south +-3 degrees: where the wall-follower holds the machine),
the reachability search of ``tcb_reachability.py`` (best first, at most ``--max-seconds`` each)
looks for a sequence of agent decisions that reaches the goal, under the paper's hand-over and
under the ``lookahead`` hand-over with several forward-looking side rays (angle from straight
ahead / reach). A goal sequence found is replayed on a fresh environment; a start counts as
passable when the replay reaches the goal.

    .venv/bin/python tools/handover_sweep.py [--max-seconds 40]
        [--json docs/reachability_junction2.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import tcb_reachability as reach

from lhd_mujoco.config import PointRef
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.learning.experiment import load_experiment

LA = "tcb_dqn_network_lookahead"
VARIANTS = {
    "paper": ("tcb_dqn_network", []),
    "lookahead 60/6": (LA, ["env.radar.lookahead_angle=60", "env.radar.lookahead_range=6"]),
    "lookahead 45/8": (LA, ["env.radar.lookahead_angle=45", "env.radar.lookahead_range=8"]),
    "lookahead 30/10": (LA, ["env.radar.lookahead_angle=30", "env.radar.lookahead_range=10"]),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-seconds", type=float, default=40.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    out = {}
    for name, (experiment, overrides) in VARIANTS.items():
        rows = []
        for x in (39.4, 39.9, 40.4):
            for yaw in (-93.0, -90.0, -87.0):
                cfg = load_experiment(experiment, overrides).env
                start = PointRef(xy=(x, -12.0), yaw=yaw)
                cfg = dataclasses.replace(
                    cfg, scenario=dataclasses.replace(cfg.scenario, start=start)
                )
                env = TcbEnv(config=cfg)
                env.reset(seed=0)
                y_hand = float(env.lhd.front_axle()[1])
                t = time.perf_counter()
                res = reach.search(env, 10**9, "best", args.max_seconds)
                ok = None
                if res["goal"]:
                    ok = reach.replay(lambda c=cfg: TcbEnv(config=c), 0, res["goal"])
                    ok = ok["goal_reached"]
                rows.append(
                    {
                        "x": x,
                        "yaw": yaw,
                        "handover_y": y_hand,
                        "nodes": res["nodes"],
                        "exhausted": res["exhausted"],
                        "goal": res["goal"],
                        "replay_ok": ok,
                        "seconds": time.perf_counter() - t,
                    }
                )
                print(
                    f"{name}: x {x} yaw {yaw}: first decision at y = {y_hand:.1f} m, "
                    f"{res['nodes']} decisions{' (exhausted)' if res['exhausted'] else ''}, "
                    f"goal {'reached (replayed: ' + str(ok) + ')' if res['goal'] else 'not found'}",
                    flush=True,
                )
        passable = sum(bool(r["replay_ok"]) for r in rows)
        out[name] = {
            "experiment": experiment,
            "overrides": overrides,
            "starts": rows,
            "passable": passable,
        }
        print(f"{name}: passable from {passable} of {len(rows)}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()

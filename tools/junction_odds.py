#!/usr/bin/env python3
"""How learnable is each junction under a TCB hand-over? Every sequence, junction by junction.

From the scenario's start (or ``--start X,Y,YAW``), every sequence of the agent's decisions is
tried on copies of the environment (no pruning but crashes) until the front axle is
``--beyond`` m past junction ``--junction`` along the route (1-based; 0: the goal) or
``--depth`` decisions. It prints how many sequences pass, how many end (crash, step limit,
goal elsewhere) or run out of depth, and the chance that uniformly random decisions pass
(sum of n_actions^-length): a per-junction measure of how much room the hand-over leaves the
agent, cheaper than ``tcb_goal_sequences.py`` on the whole route.

    .venv/bin/python tools/junction_odds.py --config tcb_dqn_network --junction 1
    .venv/bin/python tools/junction_odds.py --config tcb_dqn_network --junction 0 \\
        --start 39.9,-12,-90
"""

from __future__ import annotations

import argparse
import copy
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


def odds(env: TcbEnv, junction: int, beyond: float, depth: int) -> dict:
    """Enumerate every decision sequence from ``env`` (reset); see the module docstring."""
    lhd = env.lhd
    marks = lhd.scenario.junctions_along_route()
    target = marks[junction - 1] + beyond if junction else None
    reach._share_tiles(env)
    n = env.action_space.n
    passed: list[list[int]] = []
    ended = deep = steps = 0
    stack: list[tuple[TcbEnv, list[int]]] = [(env, [])]
    while stack:
        node, seq = stack.pop()
        for action in range(n):
            child = copy.deepcopy(node, reach._shared_models(node))
            _, _, terminated, truncated, info = child.step(action)
            steps += 1
            s = [*seq, action]
            if target is None:
                ok = bool(info["goal_reached"])
            else:
                ok = (not terminated) and reach._progress(child) > target
            if ok:
                passed.append(s)
            elif terminated or truncated:
                ended += 1
            elif len(s) >= depth:
                deep += 1
            else:
                stack.append((child, s))
    return {
        "passed": len(passed),
        "ended": ended,
        "out_of_depth": deep,
        "decisions_simulated": steps,
        "chance": sum(float(n) ** -len(p) for p in passed),
        "lengths": sorted({len(p) for p in passed}),
        "examples": passed[:5],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="tcb_dqn_network")
    parser.add_argument("--set", action="append", default=[], metavar="env.KEY=VALUE")
    parser.add_argument("--junction", type=int, default=1, help="1-based; 0 = the goal")
    parser.add_argument("--beyond", type=float, default=5.0)
    parser.add_argument("--depth", type=int, default=12)
    parser.add_argument("--start", help="X,Y,YAW: the front frame's hinge [m, m, deg]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    cfg = load_experiment(args.config, args.set).env
    if args.start:
        x, y, yaw = (float(v) for v in args.start.split(","))
        start = PointRef(xy=(x, y), yaw=yaw)
        cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, start=start))
    env = TcbEnv(config=cfg)
    _, info = env.reset(seed=args.seed)
    where = reach._progress(env)
    t0 = time.perf_counter()
    res = odds(env, args.junction, args.beyond, args.depth)
    res.update(
        config=args.config,
        overrides=args.set,
        start=args.start,
        junction=args.junction,
        first_decision_m=where,
        first_decision_xy=[float(v) for v in env.lhd.front_axle()],
        seconds=time.perf_counter() - t0,
    )
    print(
        f"{args.config} {' '.join(args.set)} start {args.start or 'scenario'}: first decision at "
        f"{where:.1f} m; junction {args.junction or 'goal'}: {res['passed']} sequences pass "
        f"(lengths {res['lengths']}), {res['ended']} end, {res['out_of_depth']} out of depth; "
        f"random decisions pass with probability {res['chance']:.4f} "
        f"({res['decisions_simulated']} decisions, {res['seconds']:.0f} s)",
        flush=True,
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""How many sequences of TCB decisions reach a scenario's goal? Every sequence, no pruning.

From the scenario's start every sequence of the agent's decisions (decrease / increase the
articulation, each for one decision period; the wall-follower drives wherever the radar pattern
holds) is tried on copies of the environment up to ``--depth`` decisions. It prints how many
reach the goal and how many end otherwise (a crash or the step limit), the goal sequences, and
the chance that uniformly random decisions reach the goal (sum of 2^-length): a measure of how
much room a junction leaves the agent (``docs/real_scans.md``). The reachability search
(``tools/tcb_reachability.py``) answers the other question, whether any sequence passes.

    .venv/bin/python tools/tcb_goal_sequences.py --scenario jinchuan_drift --machine lhd_3t \\
        --set tcb_speed=1.0 [--depth 11]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import tcb_reachability as reach

from lhd_mujoco.config import parse_override
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.machine.presets import machine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="jinchuan_drift")
    parser.add_argument("--machine", default=None, help="a machine preset (default lhd_14t)")
    parser.add_argument("--set", action="append", default=[], help="EnvCfg override KEY=VALUE")
    parser.add_argument("--depth", type=int, default=11, help="longest sequence tried")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    kwargs: dict = {"scenario": args.scenario}
    if args.machine:
        kwargs["lhd"] = machine(args.machine)
    for item in args.set:
        kwargs.update(parse_override(item))
    env = TcbEnv(**kwargs)
    env.reset(seed=args.seed)
    reach._share_tiles(env)
    t0 = time.perf_counter()
    frontier: list[tuple[TcbEnv, list[int]]] = [(env, [])]
    goals: list[list[int]] = []
    ends = steps = 0
    while frontier:
        node, seq = frontier.pop()
        for action in range(env.action_space.n):
            child = copy.deepcopy(node, reach._shared_models(node))  # models shared
            _, _, terminated, truncated, info = child.step(action)
            steps += 1
            if info["goal_reached"]:
                goals.append([*seq, action])
            elif terminated or truncated:
                ends += 1
            elif len(seq) + 1 < args.depth:
                frontier.append((child, [*seq, action]))
    chance = sum(2.0 ** -len(g) for g in goals)
    print(
        f"{args.scenario} ({args.machine or 'lhd_14t'}, {' '.join(args.set) or 'defaults'}): "
        f"{len(goals)} sequences reach the goal, {ends} end otherwise "
        f"({steps} decisions in {time.perf_counter() - t0:.0f} s); random decisions reach the "
        f"goal with probability {chance:.3f}"
    )
    names = env.lhd.task.action_names()
    for g in goals[:10]:
        print("  " + ", ".join(names[a] for a in g))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Where can pure DQN turn? Drives of all "forward" decisions with one turning decision (or a
run of them) at decision n, for every n, in an experiment's environment (the paper's pure DQN
on the intersection by default): the return, the decisions taken, whether the goal was reached
and the final state. It shows how narrow the window of the turn is, the measurement behind
``configs/learners/multistep.toml`` (docs/beyond_the_paper.md).

    .venv/bin/python tools/dqn_turn_window.py [--config dqn_intersection] [--turn right]
        [--repeat 1] [--first 6] [--last 18]
"""

from __future__ import annotations

import argparse

from lhd_mujoco.envs.make import action_names, make_env
from lhd_mujoco.learning.experiment import load_experiment


def drive(env, actions: list[int], forward: int, seed: int = 0) -> tuple[float, int, bool, list]:
    """Return, decisions, goal reached and the final state of ``actions`` then ``forward``."""
    obs, _ = env.reset(seed=seed)
    ret, n = 0.0, 0
    while True:
        a = actions[n] if n < len(actions) else forward
        obs, r, terminated, truncated, info = env.step(a)
        ret, n = ret + float(r), n + 1
        if terminated or truncated:
            return ret, n, bool(info.get("goal_reached")), [round(float(x), 2) for x in obs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="dqn_intersection", help="an experiment")
    parser.add_argument("--turn", default="right", help="the turning action's name")
    parser.add_argument("--repeat", type=int, default=1, help="turning decisions in a row")
    parser.add_argument("--first", type=int, default=6, help="first decision tried (0-based)")
    parser.add_argument("--last", type=int, default=18, help="last decision tried")
    args = parser.parse_args()
    env = make_env(load_experiment(args.config).env)
    names = action_names(env)
    forward, turn = names.index("forward"), names.index(args.turn)
    ret, n, goal, obs = drive(env, [], forward)
    print(f"all forward: return {ret:.1f} in {n} decisions, goal {goal}, final state {obs}")
    for k in range(args.first, args.last + 1):
        ret, n, goal, obs = drive(env, [forward] * k + [turn] * args.repeat, forward)
        print(f"{args.turn} x{args.repeat} at decision {k + 1}: return {ret:.1f} in {n} "
              f"decisions, goal {goal}, final state {obs}")  # fmt: skip
    env.close()


if __name__ == "__main__":
    main()

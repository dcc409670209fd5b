#!/usr/bin/env python3
"""The greedy policy of a run's checkpoint, decision by decision: where each decision falls
along the route, the state, the Q-values of each action and the action taken, and how the
episode ends. For a look at why a policy fails at a junction (e.g. Q-values that hardly differ
at the hand-over states).

    .venv/bin/python tools/greedy_trace.py runs/NAME [--checkpoint PATH] [--seed 0]
    .venv/bin/python tools/greedy_trace.py runs/NAME --last 20   # one line per checkpoint

With ``--last N`` it runs the greedy policy of each of the run's last N checkpoints and prints
how each episode ends (how steady a policy is over training, which the final one alone hides).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lhd_mujoco.config import ExperimentCfg, from_dict
from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.learning.dqn import DQNAgent
from lhd_mujoco.learning.workers import EnvSpec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--checkpoint", type=Path, help="default: the run's last checkpoint")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--last", type=int, default=0, help="the last N checkpoints, briefly")
    args = parser.parse_args()
    cfg = from_dict(ExperimentCfg, json.loads((args.run / "config.json").read_text()))
    env = make_env(cfg.env, cfg.algorithm)
    spec = EnvSpec.of(env)
    checkpoints = sorted((args.run / "checkpoints").glob("*.pt"))
    if args.last:
        goals = 0
        for ck in checkpoints[-args.last :]:
            line = trace(env, spec, cfg, ck, args.seed, verbose=False)
            goals += "goal True" in line
            print(f"{ck.name}: {line}")
        print(f"greedy at the goal from {goals} of the last {min(args.last, len(checkpoints))}")
        return
    print(trace(env, spec, cfg, args.checkpoint or checkpoints[-1], args.seed, verbose=True))


def trace(env, spec, cfg, ck: Path, seed: int, verbose: bool) -> str:
    """One greedy episode of checkpoint ``ck``; returns how it ended."""
    state = torch.load(ck, weights_only=False)
    agent = DQNAgent(spec.n_inputs, spec.n_actions, cfg.dqn, cfg.seed, spec.observation_scale)
    agent.load_state_dict(state["agent"])
    if verbose:
        print(f"{ck}: after episode {state['episode']}, {agent.decisions} decisions")
        print("states:", spec.observation_names, "actions:", spec.action_names)
    obs, info = env.reset(seed=seed)
    lhd = inner(env)
    route = lhd.scenario.route
    for k in range(lhd.cfg.scenario.max_steps):
        q = agent.q_values(obs)
        a = int(np.argmax(q))
        s = route.project(lhd.front_axle())
        if verbose:
            print(f"{k:3d} s={s:5.1f} m  state {np.round(obs, 2)}  Q {np.round(q, 2)}  -> {a}")
        obs, reward, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return (
        f"end: reward {reward:.0f}, crashed {info['crashed']}, goal {info['goal_reached']}, "
        f"at {route.project(lhd.front_axle()):.1f} m along the route"
    )


if __name__ == "__main__":
    main()

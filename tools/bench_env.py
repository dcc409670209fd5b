#!/usr/bin/env python3
"""Benchmark: environment decisions per second for the DQN and TCB action sets and for the TCB
wrapper, and the share of wall time spent outside ``mj_step`` (target: under 20 %).

    .venv/bin/python tools/bench_env.py [--scenario intersection] [--decisions 400]

Each decision holds its action for 1 s of simulated time (the paper's step). Policies are
seeded random choices; episodes are reset when they end (reset time is included).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv


class PhysicsClock:
    """Wraps ``mujoco.mj_step`` to add up the time spent inside it."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0
        self._orig = mujoco.mj_step

    def __enter__(self) -> PhysicsClock:
        orig = self._orig

        def timed(m, d, nstep=1):
            t0 = time.perf_counter()
            orig(m, d, nstep)
            self.seconds += time.perf_counter() - t0
            self.steps += nstep

        mujoco.mj_step = timed
        return self

    def __exit__(self, *exc) -> None:
        mujoco.mj_step = self._orig


def run(env, decisions: int, seed: int = 0) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    n = 0
    with PhysicsClock() as clock:
        t0 = time.perf_counter()
        env.reset(seed=seed)
        while n < decisions:
            _, _, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
            n += 1
            if term or trunc:
                env.reset(seed=seed + n)
        wall = time.perf_counter() - t0
    return {
        "decisions/s": n / wall,
        "physics steps/s": clock.steps / wall,
        "outside mj_step": 1.0 - clock.seconds / wall,
        "env steps/decision": clock.steps / n / round(1.0 / 0.005),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="intersection", help="bundled scenario name")
    parser.add_argument("--decisions", type=int, default=400)
    args = parser.parse_args()
    t0 = time.perf_counter()
    configs = {
        "dqn action set": LhdTunnelEnv(scenario=args.scenario, action_set="dqn"),
        "tcb action set": LhdTunnelEnv(scenario=args.scenario, action_set="tcb"),
        "TCB wrapper (follower + agent)": TcbEnv(scenario=args.scenario),
    }
    print(
        f"scenario {args.scenario}: {configs['dqn action set'].model.ngeom} geoms, "
        f"built in {time.perf_counter() - t0:.1f} s; {args.decisions} decisions each, 1 s each"
    )
    print(
        f"{'configuration':34s} {'decisions/s':>12s} {'physics steps/s':>16s} "
        f"{'env steps/decision':>19s} {'outside mj_step':>16s}"
    )
    for name, env in configs.items():
        r = run(env, args.decisions)
        print(
            f"{name:34s} {r['decisions/s']:12.1f} {r['physics steps/s']:16.0f} "
            f"{r['env steps/decision']:19.2f} {100 * r['outside mj_step']:15.1f}%"
        )


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Benchmark: wall-clock and environment decisions per second of TCB-DQN on the intersection
scene for 200 episodes, and of DQN for the same number (no recording, no progress bar).

    .venv/bin/python tools/bench_train.py [--episodes 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import train

RUNS = {"TCB-DQN (Eq. 9)": "tcb_dqn_intersection", "DQN (Eq. 8)": "dqn_intersection"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(
        f"{'algorithm':18s} {'episodes':>8s} {'wall [s]':>9s} {'agent decisions':>16s} "
        f"{'env steps':>10s} {'decisions/s':>12s} {'env steps/s':>12s} {'successes':>10s}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for label, name in RUNS.items():
            cfg = load_experiment(
                name,
                [
                    f"episodes={args.episodes}",
                    f"seed={args.seed}",
                    "record='none'",
                    "checkpoint_every=0",
                ],
            )
            t0 = time.perf_counter()
            run = train(cfg, Path(tmp) / name, progress=False, record="none")
            wall = time.perf_counter() - t0
            rows = run.rows()
            agent = sum(int(r["agent_steps"]) for r in rows)
            steps = sum(int(r["length"]) for r in rows)
            ok = sum(int(r["success"]) for r in rows)
            print(
                f"{label:18s} {len(rows):8d} {wall:9.1f} {agent:16d} {steps:10d} "
                f"{agent / wall:12.1f} {steps / wall:12.1f} {ok:10d}"
            )


if __name__ == "__main__":
    main()

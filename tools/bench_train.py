#!/usr/bin/env python3
"""Benchmark: wall-clock and agent decisions per second of training on the intersection scene,
TCB-DQN and DQN, with one worker (the learner acts and learns online in one process) and with
one worker per core, in one run (no recording, no progress bar).

    .venv/bin/python tools/bench_train.py [--episodes 200] [--seed 0] [--workers 1,0]
                                           [--algorithms tcb_dqn,dqn]
    .venv/bin/python tools/bench_train.py --experiment tcb_dqn_jinchuan --episodes 4 \
        env.scenario=jinchuan_mine             # another experiment, with overrides

``--workers``: the worker counts to compare (0 = every core, the training default). Wall-clock
includes starting the worker processes and exporting the policy, as a real run's does. The
peak resident memory is the benchmark process's so far (the learner) and its largest finished
worker's.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

RUNS = {
    "tcb_dqn": ("TCB-DQN (Eq. 9)", "tcb_dqn_intersection"),
    "dqn": ("DQN (Eq. 8)", "dqn_intersection"),
}


def main() -> None:
    # imported here, not at the top: the spawned workers import this script again, and need
    # none of the learner's modules (torch)
    from lhd_mujoco.learning.experiment import load_experiment
    from lhd_mujoco.learning.train import train
    from lhd_mujoco.learning.workers import available_cores, resolve_workers

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", default="1,0", help="comma-separated counts (0 = all cores)")
    parser.add_argument("--algorithms", default="tcb_dqn,dqn")
    parser.add_argument("--experiment", help="one experiment (name or TOML) instead")
    parser.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = parser.parse_args()
    runs = [(RUNS[a][0], RUNS[a][1]) for a in args.algorithms.split(",")]
    if args.experiment:
        runs = [(str(args.experiment)[:18], args.experiment)]
    counts = [resolve_workers(int(w)) for w in args.workers.split(",")]
    print(f"{available_cores()} cores available")
    print(
        f"{'algorithm':18s} {'workers':>7s} {'episodes':>8s} {'wall [s]':>9s} "
        f"{'agent decisions':>16s} {'env steps':>10s} {'decisions/s':>12s} {'env steps/s':>12s} "
        f"{'speed-up':>9s} {'successes':>10s} {'RSS learner/worker [MiB]':>25s}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for label, name in runs:
            base = None
            for workers in counts:
                cfg = load_experiment(
                    name,
                    [
                        f"episodes={args.episodes}",
                        f"seed={args.seed}",
                        f"workers={workers}",
                        "record='none'",
                        "checkpoint_every=0",
                        *args.overrides,
                    ],
                )
                t0 = time.perf_counter()
                run = train(cfg, Path(tmp) / f"{name}-w{workers}", progress=False, record="none")
                wall = time.perf_counter() - t0
                rows = run.rows()
                agent = sum(int(r["agent_steps"]) for r in rows)
                steps = sum(int(r["length"]) for r in rows)
                ok = sum(int(r["success"]) for r in rows)
                rate = agent / wall
                base = base or steps / wall  # the speed-up: of env steps (every step counts)
                mine = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
                child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
                print(
                    f"{label:18s} {workers:7d} {len(rows):8d} {wall:9.1f} {agent:16d} "
                    f"{steps:10d} {rate:12.1f} {steps / wall:12.1f} {steps / wall / base:8.2f}x "
                    f"{ok:10d} {mine:17.0f} / {child:5.0f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()

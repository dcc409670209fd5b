#!/usr/bin/env python3
"""Benchmark: wall-clock and agent decisions per second of training on the intersection scene,
TCB-DQN and DQN, with one worker (the learner acts and learns online in one process) and with
one worker per core, in one run (no recording, no progress bar).

    .venv/bin/python tools/bench_train.py [--episodes 200] [--seed 0] [--workers 1,0]
                                           [--algorithms tcb_dqn,dqn]
    .venv/bin/python tools/bench_train.py --experiment tcb_dqn_jinchuan --episodes 4 \
        env.scenario=jinchuan_mine             # another experiment, with overrides

``--workers``: the worker counts to compare (0 = every core, the training default). Wall-clock
includes starting the worker processes and exporting the policy, as a real run's does. Each
run trains in a fresh process; peak RSS: the most resident memory it and its workers held
together, sampled every 0.2 s. Balance: the workers' busy share within the rounds (the
episodes' summed time over workers x each round's longest episode): the speed-up that free
cores would give is at most workers x balance.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import threading
import time
from pathlib import Path

RUNS = {
    "tcb_dqn": ("TCB-DQN (Eq. 9)", "tcb_dqn_intersection"),
    "dqn": ("DQN (Eq. 8)", "dqn_intersection"),
}


@contextlib.contextmanager
def peak_rss(every: float = 0.2):
    """Yields a one-element list that holds, at the end, the peak summed RSS [bytes] of this
    process's children (and theirs), sampled every ``every`` seconds."""
    import psutil

    me, peak, stop = psutil.Process(), [0], threading.Event()

    def sample() -> None:
        while not stop.is_set():
            total = 0
            for proc in me.children(recursive=True):
                with contextlib.suppress(psutil.Error):
                    total += proc.memory_info().rss
            peak[0] = max(peak[0], total)
            stop.wait(every)

    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    try:
        yield peak
    finally:
        stop.set()
        thread.join()


def _train_once(name: str, overrides: list[str], root: str) -> tuple[float, list[dict]]:
    """One training run (in a fresh process): its wall-clock and rows."""
    from lhd_mujoco.learning.experiment import load_experiment
    from lhd_mujoco.learning.train import train

    cfg = load_experiment(name, overrides)
    t0 = time.perf_counter()
    run = train(cfg, Path(root), progress=False, record="none")
    return time.perf_counter() - t0, run.rows()


def main() -> None:
    # imported here, not at the top: the spawned processes import this script again, and the
    # training workers need none of the learner's modules (torch)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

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
        f"{'speed-up':>9s} {'successes':>10s} {'peak RSS [GiB]':>15s} {'balance':>8s}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for label, name in runs:
            base = None
            for workers in counts:
                overrides = [
                    f"episodes={args.episodes}",
                    f"seed={args.seed}",
                    f"workers={workers}",
                    "record='none'",
                    "checkpoint_every=0",
                    *args.overrides,
                ]
                root = str(Path(tmp) / f"{Path(name).stem}-w{workers}")
                # each run in a fresh process: neither its memory nor its timing inherits the
                # previous run's
                ctx = mp.get_context("spawn")
                with peak_rss() as rss, ProcessPoolExecutor(1, mp_context=ctx) as pool:
                    wall, rows = pool.submit(_train_once, name, overrides, root).result()
                agent = sum(int(r["agent_steps"]) for r in rows)
                steps = sum(int(r["length"]) for r in rows)
                ok = sum(int(r["success"]) for r in rows)
                rate = agent / wall
                # how evenly a round's episodes kept its workers busy: their summed time over
                # workers x the longest one's, summed over the rounds (1.0: none waited)
                times = [float(r["wall_time"]) for r in rows]
                rounds = [times[i : i + workers] for i in range(0, len(times), workers)]
                balance = sum(times) / max(1e-9, sum(workers * max(t) for t in rounds))
                base = base or steps / wall  # the speed-up: of env steps (every step counts)
                print(
                    f"{label:18s} {workers:7d} {len(rows):8d} {wall:9.1f} {agent:16d} "
                    f"{steps:10d} {rate:12.1f} {steps / wall:12.1f} {steps / wall / base:8.2f}x "
                    f"{ok:10d} {rss[0] / 2**30:15.2f} {balance:8.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()

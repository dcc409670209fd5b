#!/usr/bin/env python3
"""Per-run figures of TCB-DQN training on the two-intersection network, from ``episodes.csv``.

An intersection counts as passed when the episode's furthest front-axle distance along the
route (the ``progress`` column) is 5 m beyond it (the rule of ``docs/results.md``'s network
tables). For each run folder it prints the episodes run, the first episode passing each
intersection, the passes of intersection 1 and 2 per 200 episodes, the first goal, the goals in
all and in the last 50 episodes; with ``--json`` it also writes them there.

    .venv/bin/python tools/network_training_summary.py runs/route_s0 runs/route_s1 \\
        [--json docs/route_training.json]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from lhd_mujoco.envs.scenario import resolve_scenario
from lhd_mujoco.learning.experiment import load_experiment

BEYOND = 5.0


def summary(run: Path, junctions: list[float]) -> dict:
    rows = list(csv.DictReader((run / "episodes.csv").open()))
    prog = [float(r["progress"]) for r in rows]
    goal = [int(r["success"]) for r in rows]
    out: dict = {"run": str(run), "episodes": len(rows)}
    for i, s in enumerate(junctions, 1):
        passed = [p > s + BEYOND for p in prog]
        out[f"j{i}_first"] = passed.index(True) if any(passed) else None
        out[f"j{i}_passes_per_200"] = [sum(passed[k : k + 200]) for k in range(0, len(rows), 200)]
    out["goal_first"] = goal.index(1) if any(goal) else None
    out["goals"] = sum(goal)
    out["goals_per_200"] = [sum(goal[k : k + 200]) for k in range(0, len(rows), 200)]
    out["goals_last50"] = sum(goal[-50:])
    out["furthest_m"] = max(prog) if prog else None
    out["wall_s"] = sum(float(r["wall_time"]) for r in rows) if rows else 0.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    junctions = resolve_scenario(load_experiment("tcb_dqn_network").env.scenario)
    junctions = junctions.junctions_along_route()
    out = {"junctions_m": junctions, "passed_when": "front axle 5 m beyond it along the route"}
    out["runs"] = {}
    for run in args.runs:
        s = summary(run, junctions)
        out["runs"][run.name] = s
        print(json.dumps(s))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()

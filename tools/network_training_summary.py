#!/usr/bin/env python3
"""Per-run figures of TCB-DQN training on the two-intersection network, from ``episodes.csv``.

An intersection counts as passed when the episode's furthest front-axle distance along the
route (the ``progress`` column) is 5 m beyond it (``lhd_mujoco.studies.network``, the rule of
the network tables in ``docs/beyond_the_paper.md``). For each run folder it prints the episodes
run, the first episode passing each intersection, the passes of intersection 1 and 2 per 200
episodes, the first goal, the goals in all and in the last 50 episodes; with ``--json`` it also
writes them there.

    .venv/bin/python tools/network_training_summary.py runs/route_s0 runs/route_s1 \\
        [--json docs/route_training.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lhd_mujoco.studies.network import BEYOND, junctions_along_route, summary
from lhd_mujoco.studies.paper import load_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    junctions = junctions_along_route("tcb_dqn_network")
    out = {"junctions_m": junctions, "passed_when": f"front axle {BEYOND} m beyond it"}
    out["runs"] = {}
    for run in args.runs:
        s = {"run": str(run), **summary(load_rows(str(run)), junctions)}
        out["runs"][run.name] = s
        print(json.dumps(s))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()

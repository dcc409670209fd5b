#!/usr/bin/env python3
"""What the route-conditioned TCB's decisions can reach: a scripted agent on every route of an
experiment's route set, each route once, without start noise.

    .venv/bin/python tools/route_oracle.py [--config tcb_dqn_any_route] [KEY=VALUE ...]
    .venv/bin/python tools/route_oracle.py 'env.routes=["configs/routes/jinchuan_mine_map"]'

Where the agent has control it decides as a route-following controller would: the pure-pursuit
articulation towards the route 4 m ahead, rounded to the TCB actions (hold within 10 degrees,
else decrease / increase); the wall-follower, the hand-over and the radar are the experiment's
(``lhd_mujoco.studies.any_route.scripted_drive``). A route this agent does not drive to the
goal is one the learner cannot be asked to drive with these actions, this hand-over and this
follower. Prints the outcome of every route that fails and the counts.
"""

from __future__ import annotations

import argparse
import collections

from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.studies.any_route import scripted_drive


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="tcb_dqn_any_route")
    ap.add_argument("overrides", nargs="*", help="experiment overrides (KEY=VALUE)")
    args = ap.parse_args()
    try:
        drives = scripted_drive(load_experiment(args.config, args.overrides), print)
    except ValueError as e:
        raise SystemExit(f"route_oracle: {e}") from None
    counts = collections.Counter(d["outcome"] for d in drives)
    print(f"{len(drives)} routes: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()

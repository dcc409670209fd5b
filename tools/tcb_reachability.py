#!/usr/bin/env python3
"""Can TCB-DQN's actions pass a scenario's junctions at all? An exhaustive search, not learning.

From the scenario's start, every sequence of the agent's TCB decisions (decrease or increase the
articulation by one step, each held for the decision period; the wall-follower drives wherever
the radar pattern holds) is tried by depth-first search on copies of the environment, pruning
sequences that crash and states already seen (front axle within 0.2 m, headings and articulation
within 2 degrees, speed within 0.1 m/s). It prints how far along the route the best sequence
gets, which junctions some sequence passes (front axle 5 m beyond), and one sequence that reaches
the goal if any does. For comparison it drives the same route with the continuous pure-pursuit
controller along the route's drivable path (junction corners as arcs): if that passes where no
TCB sequence does, the discrete actions, not the tunnel, stop the machine.

    .venv/bin/python tools/tcb_reachability.py [--scenario network] [--max-nodes 20000]
        [--json docs/reachability.json]
    .venv/bin/python tools/tcb_reachability.py --config tcb_dqn_network_lookahead \
        --order best --max-seconds 900 --json docs/reachability_lookahead.json

With ``--json`` the figures are also written there (``lhd experiment paper`` quotes that file in
its report when the tunnel it was measured on is still the one in ``meshes/``). ``--config``
takes the environment (scenario, reward, hand-over, radar) of an experiment instead of the
defaults, and ``--set env.key=value`` overrides it. ``--order best`` expands the state furthest
along the route (less twice its distance from the route) first (a goal, if one is found,
sooner; "exhausted" then still means every
distinct state was explored); ``--max-seconds`` bounds the search. A goal sequence found is
replayed on a fresh environment and the replay's outcome is reported beside it.
"""

from __future__ import annotations

import argparse
import copy
import heapq
import itertools
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from lhd_mujoco.config import to_dict
from lhd_mujoco.envs.make import inner
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.studies.route_drive import drive_route
from lhd_mujoco.tunnel.topology import RouteGraph


def _progress(env) -> float:
    """Distance of the front axle along the scenario's route [m]."""
    lhd = inner(env)
    return lhd.scenario.route.project(lhd.front_axle()[:2])


def _key(env) -> tuple:
    lhd = inner(env)
    d, h = lhd.data, lhd.handles
    fx, fy = lhd.front_axle()[:2]
    return (
        round(fx / 0.2),
        round(fy / 0.2),
        round(math.degrees(h.front_heading(d)) / 2),
        round(math.degrees(h.rear_heading(d)) / 2),
        round(math.degrees(h.articulation(d)) / 2),
        round(h.wheel_speed(d) / 0.1),
    )


def _score(env) -> float:
    """The best-first order: progress along the route less twice the front axle's distance
    from it (a machine that runs on past a junction's turn scores less the further it goes)."""
    lhd = inner(env)
    route, xy = lhd.scenario.route, lhd.front_axle()[:2]
    s = route.project(xy)
    return s - 2.0 * float(np.linalg.norm(xy - route.position(s)[:2]))


def _share_tiles(env) -> None:
    """Compile each tile once for every copy (the models are read-only; ``_shared_models``
    shares them between copies)."""
    tiles = inner(env).tiles
    if tiles is None:
        return
    compiled: dict[tuple, object] = {}
    compile_tile = tiles._compile

    def once(walls):
        key = tuple(walls)
        if key not in compiled:
            compiled[key] = compile_tile(walls)
        return compiled[key]

    tiles._compile = once


def _shared_models(env) -> dict:
    """A deepcopy memo that shares the (read-only) compiled models: the scene's, each tile's.
    Tiles other than the current one are dropped from ``env`` first, so a copy holds one
    tile's data, not the cache's (a new MjData when it comes back to one)."""
    lhd = inner(env)
    memo = {id(lhd.model): lhd.model}
    if lhd.tiles is not None:
        lhd.tiles.keep_only(lhd._tile_key)
        for tile in lhd.tiles.compiled():
            memo[id(tile)] = tile
    return memo


def search(env, max_nodes: int, order: str = "dfs", max_seconds: float = math.inf) -> dict:
    """Search over the agent's decisions from ``env`` (already reset): depth first (``dfs``) or
    the state furthest along the route first (``best``)."""
    _share_tiles(env)
    seen: set[tuple] = set()
    best = {"progress": _progress(env), "sequence": []}
    goal: list[int] | None = None
    nodes = 0
    t0 = time.perf_counter()
    tick = itertools.count()
    next_report = 500
    stack: list = [(0.0, 0, env, [])]
    while stack and nodes < max_nodes and goal is None:
        if time.perf_counter() - t0 > max_seconds:
            break
        if nodes >= next_report:
            next_report += 500
            print(
                f"  ... {nodes} decisions, {len(stack)} open, furthest {best['progress']:.1f} m"
                f" ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
        if order == "best":
            _, _, node, seq = heapq.heappop(stack)
        else:
            _, _, node, seq = stack.pop()
        for action in range(env.action_space.n):
            child = copy.deepcopy(node, _shared_models(node))
            _, _, terminated, truncated, info = child.step(action)
            nodes += 1
            s = [*seq, action]
            progress = _progress(child)
            if progress > best["progress"]:
                best = {"progress": progress, "sequence": s}
            if info["goal_reached"]:
                goal = s
                break
            if terminated or truncated:
                continue
            k = _key(child)
            if k not in seen:
                seen.add(k)
                item = (-_score(child), next(tick), child, s)
                if order == "best":
                    heapq.heappush(stack, item)
                else:
                    stack.append(item)
    return {"nodes": nodes, "best": best, "goal": goal, "exhausted": not stack}


def replay(env_factory, seed: int, sequence: list[int]) -> dict:
    """The agent's ``sequence`` on a fresh environment: where it ends and how."""
    env = env_factory()
    _, info = env.reset(seed=seed)
    terminated = truncated = bool(info.get("episode_over"))
    for k, action in enumerate(sequence):
        if terminated or truncated:
            return {"decisions": k, "goal_reached": False, "note": "ended before the sequence"}
        _, _, terminated, truncated, info = env.step(action)
    return {
        "decisions": len(sequence),
        "goal_reached": bool(info["goal_reached"]),
        "crashed": bool(info["crashed"]),
        "progress_m": _progress(env),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="network")
    parser.add_argument("--max-nodes", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--config", help="take the environment of this experiment (name or TOML)")
    parser.add_argument(
        "--set", action="append", default=[], metavar="env.KEY=VALUE", help="override the config"
    )
    parser.add_argument("--order", choices=("dfs", "best"), default="dfs")
    parser.add_argument("--max-seconds", type=float, default=math.inf)
    args = parser.parse_args()

    t0 = time.perf_counter()
    if args.config or args.set:
        cfg = load_experiment(args.config, args.set)
        args.scenario = f"{args.config or args.scenario} ({cfg.env.scenario.tunnel})"

        def factory():
            return TcbEnv(config=cfg.env)

        env_cfg = to_dict(cfg.env)
    else:

        def factory():
            return TcbEnv(scenario=args.scenario)

        env_cfg = None
    env = factory()
    env.reset(seed=args.seed)
    lhd = inner(env)
    route = lhd.scenario.route
    junctions = lhd.scenario.junctions_along_route()
    start = _progress(env)
    print(
        f"scenario {args.scenario}: route {route.length:.1f} m, junctions at "
        + ", ".join(f"{s:.1f} m" for s in junctions)
        + f" along it; the wall-follower hands over first at {start:.1f} m"
    )
    res = search(env, args.max_nodes, args.order, args.max_seconds)
    far = res["best"]["progress"]
    print(
        f"TCB search: {res['nodes']} decisions tried in {time.perf_counter() - t0:.0f} s"
        f" ({'every distinct state explored' if res['exhausted'] else 'stopped early'})"
    )
    for i, s in enumerate(junctions, 1):
        print(f"  junction {i} ({s:.1f} m): {'passed' if far > s + 5.0 else 'never passed'}")
    print(f"  furthest along the route: {far:.1f} m, by {res['best']['sequence']}")
    print(f"  goal: {'reached by ' + str(res['goal']) if res['goal'] else 'never reached'}")
    replayed = replay(factory, args.seed, res["goal"]) if res["goal"] else None
    if replayed:
        print(f"  the goal sequence replayed on a fresh environment: {replayed}")

    # the continuous controller on the tunnel's drivable path (corners as 7 m arcs)
    graph = RouteGraph.load(Path(lhd.scenario.tunnel).parent / "route.json")
    start_xy, goal_xy = lhd.scenario.start[:2], lhd.scenario.goal[:2]
    path = graph.path(
        graph.nearest_node(start_xy, kind="end"), graph.nearest_node(goal_xy, kind="end")
    )
    xy = path.drivable_xy(radius=7.0)
    a = int(np.argmin(np.linalg.norm(xy - start_xy, axis=1)))
    b = int(np.argmin(np.linalg.norm(xy - goal_xy, axis=1)))
    t1 = time.perf_counter()
    rep = drive_route(
        lhd.scenario.tunnel, xy[a : b + 1], speed=1.6, z=float(lhd.scenario.start[2]), max_time=200
    )
    print(
        f"pure pursuit on the drivable path: {rep.progress:.1f} of {rep.route_length:.1f} m, "
        f"{rep.crash_steps} crash steps, max articulation {rep.max_articulation:.1f} deg "
        f"({time.perf_counter() - t1:.0f} s)"
    )
    if args.json:
        manifest = json.loads((Path(lhd.scenario.tunnel).parent / "manifest.json").read_text())
        figures = {
            "scenario": args.scenario,
            "tunnel_cache_key": manifest["cache_key"],
            "route_length_m": route.length,
            "junctions_m": junctions,
            "first_handover_m": start,
            "decisions_tried": res["nodes"],
            "exhausted": res["exhausted"],
            "seconds": time.perf_counter() - t0,
            "junctions_passed": [far > s + 5.0 for s in junctions],
            "furthest_m": far,
            "furthest_sequence": res["best"]["sequence"],
            "goal_sequence": res["goal"],
            "goal_replay": replayed,
            "order": args.order,
            "max_seconds": None if math.isinf(args.max_seconds) else args.max_seconds,
            "config": args.config,
            "overrides": args.set,
            "env": env_cfg,
            "pursuit": {
                "progress_m": rep.progress,
                "route_length_m": rep.route_length,
                "crash_steps": rep.crash_steps,
                "max_articulation_deg": rep.max_articulation,
            },
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_name(f".{args.json.name}.tmp")
        tmp.write_text(json.dumps(figures, indent=1) + "\n")
        os.replace(tmp, args.json)
        print(f"written: {args.json}")


if __name__ == "__main__":
    main()

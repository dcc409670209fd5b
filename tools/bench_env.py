#!/usr/bin/env python3
"""Benchmark: environment decisions per second for the DQN and TCB action sets and for the TCB
wrapper, and the share of wall time spent outside ``mj_step`` (target: under 20 %).

    .venv/bin/python tools/bench_env.py [--scenario intersection] [--decisions 400]
    .venv/bin/python tools/bench_env.py --rtf-table [--mine-map] [--decisions 30]

``--rtf-table``: the wall-follower's real-time factor in the box T-junction, the synthetic
intersection, the real drift and (``--mine-map``) the mine map, with the full model and with
tiles (``SimCfg.tiles``), timed in the same run after a warm-up episode (tiles compiled);
``--tiles 'tile_size=3 tile_margin=8'`` (repeatable) adds tiled columns with other settings
(``tiles=false`` in one makes it a full-model column: ``tiles=false static_once=false
floor_piece=0`` is the full model with the earlier physics settings),
``--drift-dir`` / ``--mine-dir`` rows for other imports (folders under meshes/);
``--machine lhd_3t --real-scan-follower`` drives every row with the class and the follower of
the real-scan experiments (the real drifts are too narrow for the default 14-t class: its
wall-follower touches a wall from the second decision on; the ``touch`` column says how
much of each row was driven in contact).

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
from lhd_mujoco.machine.presets import machine as preset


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


#: (label, folders under meshes/ to look in (the id ``scan:`` scenarios import to first), the
#: route edge to drive along, the start's distance along it)
DRIFT = ("real drift", ("jinchuan_drift_0421", "2025-04-21-11-04-46"), [4, 7], 7.0)
MINE_MAP = ("mine map", ("jinchuan_mine_map", "21_all_25_all"), [5, 8], 10.0)


def _imported_scenario(folders, along, s0: float) -> dict | None:
    """A scenario in an imported tunnel: along ``along`` (or the longest route edge)."""
    from lhd_mujoco import paths

    found = [
        paths.MESHES_DIR / f for f in folders if (paths.MESHES_DIR / f / "tunnel.xml").is_file()
    ]
    if not found:
        return None
    path = found[0]
    if along is None:
        import json

        edges = json.loads((path / "route.json").read_text())["edges"]
        edge = max(edges, key=lambda e: min(e["widths"]) * (e["length"] > 20))
        along = [edge["a"], edge["b"]]
    return {
        "tunnel": str(path),
        "start": {"xy": None, "along": along, "s": s0},
        "goal": {"xy": None, "along": along, "s": -3.0},
        "max_steps": 1000,
    }


#: ``--real-scan-follower``: the wall-follower the real-scan experiments drive with (centre
#: steering, the layered front radar; ``tests/tunnel_fixtures.main_drift_follower``).
REAL_SCAN_FOLLOWER = {
    "follower": {"steering": "centre"},
    "radar": {"front_rays": 33, "front_layers": (0.2, 0.45, 0.9)},
}


def follower_rtf(
    env, decisions: int, seed: int = 0, clock=time.perf_counter
) -> tuple[float, float, float]:
    """Simulated seconds per wall second of the wall-follower driving (crashes do not end it),
    the share of the wall time spent casting the radar (at the control rate), and the share
    of its decisions that ended in contact with the tunnel. ``clock``: ``time.process_time``
    counts this process's CPU time instead (``--cpu-time``)."""
    radar, cast = env.radar, env.radar.cast
    spent = [0.0]
    touching = 0

    def timed(*args):
        t = clock()
        out = cast(*args)
        spent[0] += clock() - t
        return out

    env.reset(seed=seed)
    radar.cast = timed
    try:
        t0 = clock()
        sim0 = env.data.time
        done = 0
        for _ in range(decisions):
            _, _, term, trunc, info = env.step(env.follow_action)
            touching += bool(info["crashed"])
            done += 1
            if term or trunc:
                break
        wall = clock() - t0
    finally:
        del radar.cast
    return (env.data.time - sim0) / wall, spent[0] / wall, touching / max(done, 1)


def rtf_table(
    decisions: int,
    mine_map: bool,
    repeats: int,
    drift_dirs: list[str] | None = None,
    mine_dirs: list[str] | None = None,
    variants: list[dict] | None = None,
    box: bool = True,
    machine: str | None = None,
    clock=time.perf_counter,
    real_scan_follower: bool = False,
) -> None:
    """``variants``: SimCfg overrides, a tiled column each (default: one, the defaults);
    ``clock``: see :func:`follower_rtf`; ``real_scan_follower``: every row driven by
    :data:`REAL_SCAN_FOLLOWER` (else the paper's wall-follower and radar)."""
    variants = variants or [{}]
    rows = []
    if box:
        rows += [
            ("box T-junction", "procedural_t_junction"),
            ("synthetic intersection", "intersection"),
        ]
    tunnels = [(DRIFT, drift_dirs)] + ([(MINE_MAP, mine_dirs)] if mine_map else [])
    for (name, folder, along, s0), dirs in tunnels:
        for one in dirs or [None]:
            scen = _imported_scenario((one,) if one else folder, along, s0)
            if scen is None:
                print(f"{name}: meshes/{one or folder[0]} not imported, skipped")
                continue
            rows.append((f"{name} ({one})" if one else name, scen))
    print(
        f"wall-follower, 1 s decisions, {decisions} decisions, best of {repeats} after a "
        f"warm-up episode (the range of the {repeats} in brackets; the repeats interleaved over "
        f"the cells); crashes do not end the run; "
        f"machine {machine or 'default'}; "
        f"{'the real-scan follower' if real_scan_follower else 'the paper follower'}; "
        f"{'CPU time of this process' if clock is time.process_time else 'wall time'}"
    )
    for i, v in enumerate(variants):
        print(f"  tiles {i}: {v or 'SimCfg defaults'}")
    head = f"{'tunnel':34s} {'geoms full':>10s} {'RTF full':>9s} {'range':>9s} {'radar':>6s}"
    head += f" {'touch':>6s}"
    for i in range(len(variants)):
        head += f" | {f'geoms t{i}':>9s} {f'RTF t{i}':>7s} {'range':>9s} {'radar':>6s}"
        head += f" {'touch':>6s}"
    print(
        head + "   (geoms t: mean over the tiles compiled; radar: share of the wall time; "
        "touch: share of the decisions that ended touching the tunnel)"
    )
    extra = {"lhd": preset(machine)} if machine else {}
    if real_scan_follower:
        extra.update(REAL_SCAN_FOLLOWER)
    # every cell's environment first, then the repeats in turn over all of them: a host whose
    # speed wanders slows every cell alike, so the ratios between cells hold
    cells: dict[tuple[int, int], LhdTunnelEnv] = {}
    for i, (_, scen) in enumerate(rows):
        for j, sim in enumerate([None, *variants]):
            if sim is not None and isinstance(scen, str) and scen.startswith("procedural"):
                break
            env = LhdTunnelEnv(
                scenario=scen,
                follower_action=True,
                terminate_on_crash=False,
                sim={"tiles": sim is not None, **(sim or {})},
                **extra,
            )
            follower_rtf(env, decisions)
            cells[i, j] = env
    runs: dict[tuple[int, int], list] = {key: [] for key in cells}
    for _ in range(repeats):
        for key, env in cells.items():
            runs[key].append(follower_rtf(env, decisions, clock=clock))
    for i, (name, _) in enumerate(rows):
        line = f"{name:34s}"
        for j in range(len(variants) + 1):
            if (i, j) not in cells:
                break
            env = cells[i, j]
            rtf, radar, touch = max(runs[i, j])
            spread = f"{min(r for r, _, _ in runs[i, j]):.0f}-{rtf:.0f}"
            models = env.tiles.compiled() if env.tiles is not None else [env.model]
            geoms = f"{np.mean([m.ngeom for m in models]):.0f}"
            sep = " " if j == 0 else " | "
            line += f"{sep}{geoms:>9s} {rtf:{9 if j == 0 else 7}.1f} {spread:>9s} "
            line += f"{100 * radar:5.1f}% {100 * touch:5.0f}%"
        print(line, flush=True)
    if box:
        best = max(r for r, _, _ in runs[0, 0])
        ratios = [
            f"{name} {max(r for r, _, _ in runs[i, 1]) / best:.2f}"
            for i, (name, _) in enumerate(rows)
            if (i, 1) in cells
        ]
        print(f"tiled (t0) against the box, best against best: {', '.join(ratios)}")
    for env in cells.values():
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="intersection", help="bundled scenario name")
    parser.add_argument("--decisions", type=int, default=400)
    parser.add_argument("--rtf-table", action="store_true", help="the RTF table (see above)")
    parser.add_argument("--mine-map", action="store_true", help="include the mine map")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument(
        "--drift-dir",
        action="append",
        metavar="FOLDER",
        help="--rtf-table: a folder under meshes/ holding an import of the real drift, instead "
        "of the default one (repeatable: a row each, e.g. imports with other parameters)",
    )
    parser.add_argument("--mine-dir", action="append", metavar="FOLDER", help="the same, mine map")
    parser.add_argument("--no-box", action="store_true", help="--rtf-table: imported tunnels only")
    parser.add_argument(
        "--tiles",
        action="append",
        default=[],
        metavar="'KEY=VALUE ...'",
        help="--rtf-table: a tiled column with these SimCfg overrides (repeatable; default one "
        "column with the defaults)",
    )
    parser.add_argument("--machine", help="--rtf-table: a machine preset (default lhd_14t)")
    parser.add_argument(
        "--real-scan-follower",
        action="store_true",
        help="--rtf-table: every row driven by the follower of the real-scan experiments "
        "(centre steering, 33 front rays in layers; use it with --machine lhd_3t, the class "
        "the real drifts are wide enough for)",
    )
    parser.add_argument(
        "--cpu-time",
        action="store_true",
        help="--rtf-table: simulated seconds per second of this process's CPU time (less "
        "sensitive to other jobs on the cores than wall time)",
    )
    args = parser.parse_args()
    if args.rtf_table:
        from lhd_mujoco.config import parse_override

        variants = []
        for text in args.tiles:
            v: dict = {}
            for one in text.split():
                v.update(parse_override(one))
            variants.append(v)
        rtf_table(
            args.decisions if args.decisions != 400 else 30,
            args.mine_map,
            args.repeats,
            args.drift_dir,
            args.mine_dir,
            variants,
            not args.no_box,
            args.machine,
            time.process_time if args.cpu_time else time.perf_counter,
            args.real_scan_follower,
        )
        return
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

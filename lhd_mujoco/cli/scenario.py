"""``lhd scenario new|check``: scenarios on an imported (or real-scan) tunnel's route graph.

``new`` routes from node N to node M (through the ``--via`` nodes, in order; node ids are drawn
in ``lhd tunnel render``), checks that the route exists and that the machine at its start does
not touch the tunnel (the machine placed there, ``mj_forward``, the environment's start
clearance), moving the start along the route to the first clear placement when the requested
one touches (and saying so), and writes the scenario TOML atomically. ``check`` resolves a
scenario file and lists where along its route the machine stands clear.

Exit codes: 0 done (``check``: the start is clear), 1 (``check``) the start touches, 2 bad
input: one line ``lhd scenario <command>: error: <file or node>: <problem>`` on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
from pathlib import Path

import numpy as np

from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, PointRef, ScenarioCfg, from_dict, load_toml


def _fail(command: str, message: str) -> int:
    print(f"lhd scenario {command}: error: {message}", file=sys.stderr)
    return 2


def machine_config(name: str) -> LhdCfg:
    """A machine preset by name (``lhd`` is the default class, ``lhd_14t``) or a TOML file of
    :class:`LhdCfg` keys."""
    from lhd_mujoco.machine.presets import PRESETS

    if name == "lhd":
        return LhdCfg()
    if name in PRESETS:
        return PRESETS[name]
    path = Path(name)
    if path.suffix == ".toml":
        return from_dict(LhdCfg, load_toml(path), where=str(path))
    raise ValueError(
        f"--machine {name}: unknown machine (known: {sorted(PRESETS)}, lhd or a TOML file)"
    )


class Placer:
    """The machine placed anywhere in one tunnel: its crash contacts as the environment's
    reset sees them (the same scene, ``mj_forward``, the start clearance)."""

    def __init__(self, scenario, lhd: LhdCfg | None = None, tiles: bool | None = None) -> None:
        """``tiles``: as ``SimCfg.tiles`` (None: the environment's default for the tunnel)."""
        from lhd_mujoco.config import SimCfg
        from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

        self.scenario = scenario
        self.env = LhdTunnelEnv(
            scenario=scenario.cfg, resolved=scenario, lhd=lhd or LhdCfg(), sim=SimCfg(tiles=tiles)
        )

    def clearance(self, front_axle_xy, yaw: float, z: float):
        """The start clearance of the machine with its front axle at ``front_axle_xy``."""
        from lhd_mujoco.envs.tunnel_env import _yaw_pitch_quat

        env, cfg = self.env, self.env.cfg
        at = dataclasses.replace(
            self.scenario,
            start=np.array([front_axle_xy[0], front_axle_xy[1], z], dtype=float),
            start_yaw=yaw,
        )
        pose, pitch = at.start_pose(cfg.lhd), at.start_pitch(cfg.lhd)
        qpos = np.concatenate(
            [[pose.x, pose.y, pose.z + cfg.lhd.wheel_radius], _yaw_pitch_quat(yaw, pitch)]
        )
        return env.place(qpos)  # as reset places it: in its tile, at rest, mj_forward

    def along_route(self, s: float):
        """The clearance of the machine at ``s`` [m] along the scenario's route, facing along it."""
        from lhd_mujoco.envs.scenario import _heading

        route = self.scenario.route
        xy = route.position(s)
        yaw = _heading(route, s)
        z = self.scenario.floor(xy) if self.scenario.floor else self.scenario.start[2]
        return self.clearance(xy, yaw, z)


def _tunnel_spec(meshdir: str) -> tuple[str, Path]:
    """(the ``tunnel`` string the TOML gets, the imported folder)."""
    from lhd_mujoco.envs.scenario import ensure_scan_tunnel

    if meshdir.startswith("scan:"):
        return meshdir, ensure_scan_tunnel(meshdir.partition(":")[2], progress=True)
    folder = Path(meshdir).resolve()
    if not (folder / "route.json").is_file() or not (folder / "tunnel.xml").is_file():
        raise ValueError(f"{meshdir}: not an imported tunnel folder (no tunnel.xml / route.json)")
    try:
        spec = str(folder.relative_to(paths.REPO_DIR))
    except ValueError:
        spec = str(folder)
    return spec, folder


def _toml_point(p: PointRef) -> str:
    parts = []
    for k in ("xy", "node", "near", "along"):
        v = getattr(p, k)
        if v is not None:
            parts.append(f"{k} = {list(v) if isinstance(v, tuple) else v}")
    if p.along is not None:
        parts.append(f"s = {p.s:g}")
    if p.yaw is not None:
        parts.append(f"yaw = {p.yaw:g}")
    return "{ " + ", ".join(parts) + " }"


def scenario_toml(cfg: ScenarioCfg, comment: str = "") -> str:
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines += [
        f"description = {cfg.description!r}".replace("'", '"'),
        f'tunnel = "{cfg.tunnel}"',
        f"start = {_toml_point(cfg.start)}",
    ]
    if cfg.mid is not None:
        lines.append(f"mid = {_toml_point(cfg.mid)}")
    if cfg.via:
        lines.append("via = [" + ", ".join(_toml_point(p) for p in cfg.via) + "]")
    lines += [f"goal = {_toml_point(cfg.goal)}", f"max_steps = {cfg.max_steps}", ""]
    return "\n".join(lines)


def _new(args: argparse.Namespace) -> int:
    from lhd_mujoco.envs.scenario import resolve_scenario
    from lhd_mujoco.tunnel.topology import RouteGraph
    from lhd_mujoco.util.atomic import atomic_write_text

    try:
        lhd = machine_config(args.machine)
        spec, folder = _tunnel_spec(args.meshdir)
        graph = RouteGraph.load(folder / "route.json")
        nodes = [args.from_node, *args.via, args.to_node]
        for n in nodes:
            if n not in graph.nodes:
                raise ValueError(
                    f"{args.meshdir}: node {n}: no such node (the route graph has nodes "
                    f"0-{max(graph.nodes)}; `lhd tunnel render {folder}` draws them)"
                )
        for a, b in itertools.pairwise(nodes):
            if a == b:
                raise ValueError(f"{args.meshdir}: node {a}: the route visits it twice in a row")
            try:
                graph.path(a, b)
            except (ValueError, KeyError):
                raise ValueError(
                    f"{args.meshdir}: nodes {a} and {b}: no route between them"
                ) from None
        route = graph.route_through(nodes)
        first_leg = graph.path(nodes[0], nodes[1])
        last_leg = graph.path(nodes[-2], nodes[-1])
        goal_s = -min(args.goal_back, 0.5 * last_leg.length)
        if args.start_s > first_leg.length:
            raise ValueError(
                f"{args.meshdir}: node {nodes[0]}: --start-s {args.start_s:g} m is beyond the "
                f"first leg ({first_leg.length:.1f} m to node {nodes[1]})"
            )

        def cfg_at(s: float) -> ScenarioCfg:
            return ScenarioCfg(
                tunnel=spec,
                start=PointRef(along=(nodes[0], nodes[1]), s=round(s, 2)),
                via=tuple(PointRef(node=n) for n in args.via),
                goal=PointRef(along=(nodes[-2], nodes[-1]), s=goal_s),
                max_steps=args.max_steps or max(40, int(route.length / 1.2)),
                description=args.description
                or f"{folder.name}: node {nodes[0]} -> {' -> '.join(map(str, nodes[1:]))}",
            )

        cfg = cfg_at(args.start_s)
        scenario = resolve_scenario(cfg)
        placer = Placer(scenario, lhd)
        s, clear = (
            args.start_s,
            placer.clearance(scenario.start[:2], scenario.start_yaw, scenario.start[2]),
        )
        first = clear
        while clear.touching and s + args.step <= first_leg.length:
            s += args.step
            scenario = resolve_scenario(cfg_at(s))
            clear = placer.clearance(scenario.start[:2], scenario.start_yaw, scenario.start[2])
        if clear.touching:
            raise ValueError(
                f"{args.meshdir}: node {nodes[0]}: the machine touches the tunnel everywhere on "
                f"the first {first_leg.length:.1f} m of the route ({first.describe()} at "
                f"s = {args.start_s:g} m)"
            )
        cfg = cfg_at(s)
    except ValueError as e:
        return _fail("new", str(e))
    if s != args.start_s:
        print(
            f"lhd scenario new: the machine at s = {args.start_s:g} m from node {nodes[0]} "
            f"touches the tunnel ({first.describe()}); the start moved along the route to "
            f"s = {s:g} m, the first clear placement"
        )
    comment = (
        f"Made by `lhd scenario new {args.meshdir} --from {nodes[0]} --to {nodes[-1]}"
        + "".join(f" --via {n}" for n in args.via)
        + f"`: route {route.length:.1f} m through nodes {list(route.nodes)}; the machine "
        f"({args.machine}) starts clear {s:g} m from node {nodes[0]}."
    )
    out = atomic_write_text(args.output, scenario_toml(cfg, comment))
    st = scenario.start
    print(
        f"lhd scenario new: {out}: {route.length:.1f} m, nodes {list(route.nodes)}, start "
        f"({st[0]:.1f}, {st[1]:.1f}) heading {math.degrees(scenario.start_yaw):.0f} deg, goal "
        f"({scenario.goal[0]:.1f}, {scenario.goal[1]:.1f}), "
        f"{len(scenario.junctions_along_route())} junction(s) on the route"
    )
    return 0


def clear_intervals(placer: Placer, step: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Distances along the route [m] and whether the machine facing along it stands clear."""
    route = placer.scenario.route
    s = np.arange(0.0, route.length + 1e-9, step)
    ok = np.array([not placer.along_route(float(v)).touching for v in s])
    return s, ok


def _runs(s: np.ndarray, ok: np.ndarray) -> list[tuple[float, float]]:
    out, start, prev = [], None, 0.0
    for v, good in zip(s, ok, strict=True):
        if good and start is None:
            start = v
        if not good and start is not None:
            out.append((start, prev))
            start = None
        prev = v
    if start is not None:
        out.append((start, prev))
    return out


def _check(args: argparse.Namespace) -> int:
    from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config

    try:
        cfg = scenario_config(args.file)
        scenario = resolve_scenario(cfg)
        if scenario.route is None:
            raise ValueError(f"{args.file}: the scenario's tunnel has no route")
        placer = Placer(scenario, machine_config(args.machine))
        start = placer.clearance(scenario.start[:2], scenario.start_yaw, scenario.start[2])
        s, ok = clear_intervals(placer, args.step)
    except ValueError as e:
        return _fail("check", str(e))
    print(
        f"lhd scenario check: {args.file}: route {scenario.route.length:.1f} m; the start "
        f"({scenario.start[0]:.1f}, {scenario.start[1]:.1f}) is "
        + ("clear" if not start.touching else f"NOT clear ({start.describe()})")
    )
    print(f"  clear placements facing along the route (every {args.step:g} m):")
    for a, b in _runs(s, ok):
        p = scenario.route.position(a)
        print(f"    s = {a:5.1f} .. {b:5.1f} m  (from ({p[0]:.1f}, {p[1]:.1f}))")
    print(f"  {int(ok.sum())} of {len(ok)} placements clear")
    return 1 if start.touching else 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    sc = subparsers.add_parser("scenario", help="make and check scenarios on a route graph")
    sub = sc.add_subparsers(dest="scenario_command", required=True, metavar="COMMAND")
    new = sub.add_parser(
        "new",
        help="a scenario from node N to node M (via K ...) with a start where the machine is clear",
    )
    new.add_argument("meshdir", help="an imported tunnel folder (meshes/<id>) or scan:<file>")
    new.add_argument("--from", dest="from_node", type=int, required=True, help="start node id")
    new.add_argument("--to", dest="to_node", type=int, required=True, help="goal node id")
    new.add_argument(
        "--via", type=int, action="append", default=[], help="node passed (repeatable, in order)"
    )
    new.add_argument(
        "--machine",
        default="lhd",
        help="machine class to check (a preset such as lhd_3t; lhd = lhd_14t; or a TOML)",
    )
    new.add_argument("--start-s", type=float, default=0.0, help="start this far from N [m]")
    new.add_argument("--step", type=float, default=0.5, help="start search step [m]")
    new.add_argument("--goal-back", type=float, default=4.0, help="goal this far before M [m]")
    new.add_argument("--max-steps", type=int, default=0, help="step limit (default from length)")
    new.add_argument("--description", default="")
    new.add_argument("-o", "--output", required=True, help="the scenario TOML to write")
    new.set_defaults(func=_new)
    chk = sub.add_parser("check", help="whether a scenario's start is clear; clear placements")
    chk.add_argument("file", help="a scenario TOML or a bundled name")
    chk.add_argument("--machine", default="lhd")
    chk.add_argument("--step", type=float, default=1.0, help="placement spacing [m]")
    chk.set_defaults(func=_check)

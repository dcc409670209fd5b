"""``lhd scenario new|routes|check``: scenarios on an imported (or real-scan) tunnel's route
graph.

``new`` routes from node N to node M (through the ``--via`` nodes, in order; node ids are drawn
in ``lhd tunnel render``), checks that the route exists and that the machine at its start does
not touch the tunnel (the machine placed there, ``mj_forward``, the environment's start
clearance), nor when it stands ``--margin`` m to either side or turned ``--yaw-margin``
degrees either way (``START_MARGIN``), moving the start along the route to the first such
placement when the requested one is not (and saying so), and writes the scenario TOML
atomically. ``routes`` writes one
such scenario for every route from a drift end to another through 1..N junctions (a route set
for training on many routes; the folder's files appear together or not at all). ``check``
resolves a scenario file, says whether its start is clear with the margin around it, and lists
where along its route the machine stands clear with that margin (``--margin 0 --yaw-margin 0``:
the placements alone).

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

#: How far around a scenario's start the machine must stand clear too: sideways [m] and turned
#: either way [deg] (``--margin``, ``--yaw-margin``; 0 and 0: only where it is placed). Placed
#: where it first stands clear, a start at a drift end is one the machine cannot leave: on the
#: mine map 22 of the 32 route starts touch the floor rising into the end face when turned 5
#: degrees or standing 0.25 m aside, and the drive from node 14 meets it 1.3 m on. 0.25 m is
#: the route experiment's start noise (docs/beyond_the_paper.md, "Where the teacher fails").
START_MARGIN = (0.25, 5.0)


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

    def around(
        self, front_axle_xy, yaw: float, z: float, margin: tuple[float, float] = START_MARGIN
    ):
        """The clearance of the machine placed as :meth:`clearance` places it and at the 8
        placements ``margin`` = (sideways [m], turned [deg]) around it (on the floor where
        each stands): the first that touches (saying where it stood), else the centre's."""
        centre = self.clearance(front_axle_xy, yaw, z)
        if centre.touching:
            return centre
        xy = np.asarray(front_axle_xy, dtype=float)[:2]
        side = np.array([-math.sin(yaw), math.cos(yaw)])
        for dl, dyaw in itertools.product((0.0, *_pm(margin[0])), (0.0, *_pm(margin[1]))):
            if not (dl or dyaw):
                continue
            p = xy + dl * side
            clear = self.clearance(p, yaw + math.radians(dyaw), self._floor_z(p, z))
            if clear.touching:
                where = f"{abs(dl):g} m to its {'left' if dl > 0 else 'right'}" if dl else ""
                turn = f"turned {dyaw:+g} deg" if dyaw else ""
                at = " and ".join(w for w in (where, turn) if w)
                return dataclasses.replace(clear, geoms=f"{clear.geoms} ({at})")
        return centre

    def _floor_z(self, xy, default: float) -> float:
        sc = self.scenario
        return float(sc.floor(xy)) if sc.floor else default

    def along_route(self, s: float, margin: tuple[float, float] | None = None):
        """The clearance of the machine at ``s`` [m] along the scenario's route, facing along it
        (with ``margin``: and around it, as :meth:`around`)."""
        from lhd_mujoco.envs.scenario import _heading

        route = self.scenario.route
        xy = route.position(s)
        at = (xy, _heading(route, s), self._floor_z(xy, self.scenario.start[2]))
        return self.clearance(*at) if margin is None else self.around(*at, margin)


def _pm(v: float) -> tuple[float, ...]:
    return (-v, v) if v else ()


def margin_text(margin: tuple[float, float]) -> str:
    return f"{margin[0]:g} m to either side or {margin[1]:g} deg turned"


def _tunnel_spec(meshdir: str) -> tuple[str, Path]:
    """(the ``tunnel`` string the TOML gets, the imported folder)."""
    from lhd_mujoco.envs.scenario import ensure_scan_tunnel

    if meshdir.startswith("scan:"):
        return meshdir, ensure_scan_tunnel(meshdir.partition(":")[2], progress=True)
    if meshdir.startswith("synthetic:"):
        from lhd_mujoco.machine.envelope import import_params
        from lhd_mujoco.tunnel.errors import TunnelImportError
        from lhd_mujoco.tunnel.pipeline import ensure_synthetic_tunnel

        try:
            result = ensure_synthetic_tunnel(meshdir.partition(":")[2], import_params())
        except TunnelImportError as e:
            raise ValueError(f"{meshdir}: {e}") from None
        return meshdir, Path(result.out_dir)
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


@dataclasses.dataclass
class Made:
    """A scenario made on a route graph by :func:`make_scenario`."""

    cfg: ScenarioCfg
    scenario: object  # the resolved Scenario
    route_nodes: list[int]
    route_length: float  # [m]
    start_s: float  # where the start ended up [m from the first node]
    moved_from: object | None  # the requested start's clearance when the start moved


def check_nodes(graph, nodes: list[int], meshdir: str) -> None:
    """ValueError naming the node when a node is missing or two in a row are not connected."""
    for n in nodes:
        if n not in graph.nodes:
            raise ValueError(
                f"{meshdir}: node {n}: no such node (the route graph has nodes "
                f"0-{max(graph.nodes)}; `lhd tunnel render {meshdir}` draws them)"
            )
    for a, b in itertools.pairwise(nodes):
        if a == b:
            raise ValueError(f"{meshdir}: node {a}: the route visits it twice in a row")
        try:
            graph.path(a, b)
        except (ValueError, KeyError):
            raise ValueError(f"{meshdir}: nodes {a} and {b}: no route between them") from None


def make_scenario(
    spec: str,
    name: str,
    graph,
    nodes: list[int],
    lhd: LhdCfg,
    start_s: float = 0.0,
    step: float = 0.5,
    goal_back: float = 4.0,
    max_steps: int = 0,
    description: str = "",
    placer: Placer | None = None,
    margin: tuple[float, float] = START_MARGIN,
) -> tuple[Made, Placer]:
    """The scenario from ``nodes[0]`` through ``nodes[1:-1]`` to ``nodes[-1]`` of ``graph``
    (the tunnel ``spec``, folder ``name``): the goal ``goal_back`` m before the last node, the
    start at ``start_s`` m from the first or, where the machine touches the tunnel there or
    within ``margin`` of it (:meth:`Placer.around`), at the first placement after it (``step``
    apart) on the first leg where it does not. ``placer`` (one per tunnel) is reused when
    given. ValueError when no placement on the first leg is clear."""
    from lhd_mujoco.envs.scenario import resolve_scenario

    route = graph.route_through(nodes)
    first_leg = graph.path(nodes[0], nodes[1])
    last_leg = graph.path(nodes[-2], nodes[-1])
    goal_s = -min(goal_back, 0.5 * last_leg.length)
    if start_s > first_leg.length:
        raise ValueError(
            f"{spec}: node {nodes[0]}: the start {start_s:g} m from it is beyond the first leg "
            f"({first_leg.length:.1f} m to node {nodes[1]})"
        )

    def cfg_at(s: float) -> ScenarioCfg:
        return ScenarioCfg(
            tunnel=spec,
            start=PointRef(along=(nodes[0], nodes[1]), s=round(s, 2)),
            via=tuple(PointRef(node=n) for n in nodes[1:-1]),
            goal=PointRef(along=(nodes[-2], nodes[-1]), s=goal_s),
            max_steps=max_steps or max(40, int(route.length / 1.2)),
            description=description
            or f"{name}: node {nodes[0]} -> " + " -> ".join(map(str, nodes[1:])),
        )

    s = start_s
    scenario = resolve_scenario(cfg_at(s))
    placer = placer or Placer(scenario, lhd)
    clear = first = placer.around(scenario.start, scenario.start_yaw, scenario.start[2], margin)
    while clear.touching and s + step <= first_leg.length:
        s += step
        scenario = resolve_scenario(cfg_at(s))
        clear = placer.around(scenario.start, scenario.start_yaw, scenario.start[2], margin)
    if clear.touching:
        raise ValueError(
            f"{spec}: node {nodes[0]}: the machine touches the tunnel everywhere on the first "
            f"{first_leg.length:.1f} m of the route, or within {margin_text(margin)} "
            f"({first.describe()} at s = {start_s:g} m)"
        )
    made = Made(
        cfg_at(s), scenario, list(route.nodes), route.length, s, first if s != start_s else None
    )
    return made, placer


def _new(args: argparse.Namespace) -> int:
    from lhd_mujoco.tunnel.topology import RouteGraph
    from lhd_mujoco.util.atomic import atomic_write_text

    nodes = [args.from_node, *args.via, args.to_node]
    try:
        margin = _margin(args)
        lhd = machine_config(args.machine)
        spec, folder = _tunnel_spec(args.meshdir)
        graph = RouteGraph.load(folder / "route.json")
        check_nodes(graph, nodes, args.meshdir)
        made, _ = make_scenario(
            spec,
            folder.name,
            graph,
            nodes,
            lhd,
            args.start_s,
            args.step,
            args.goal_back,
            args.max_steps,
            args.description,
            margin=margin,
        )
    except ValueError as e:
        return _fail("new", str(e))
    if made.moved_from is not None:
        print(
            f"lhd scenario new: the machine at s = {args.start_s:g} m from node {nodes[0]} "
            f"touches the tunnel ({made.moved_from.describe()}); the start moved along the "
            f"route to s = {made.start_s:g} m, the first placement clear, and "
            f"{margin_text(margin)}"
        )
    comment = (
        f"Made by `lhd scenario new {args.meshdir} --from {nodes[0]} --to {nodes[-1]}"
        + "".join(f" --via {n}" for n in args.via)
        + _margin_flags(margin)
        + f"`: route {made.route_length:.1f} m through nodes {made.route_nodes}; the machine "
        f"({args.machine}) starts clear {made.start_s:g} m from node {nodes[0]}, and "
        f"{margin_text(margin)}."
    )
    out = atomic_write_text(args.output, scenario_toml(made.cfg, comment))
    sc = made.scenario
    st = sc.start
    print(
        f"lhd scenario new: {out}: {made.route_length:.1f} m, nodes {made.route_nodes}, start "
        f"({st[0]:.1f}, {st[1]:.1f}) heading {math.degrees(sc.start_yaw):.0f} deg, goal "
        f"({sc.goal[0]:.1f}, {sc.goal[1]:.1f}), "
        f"{len(sc.junctions_along_route())} junction(s) on the route"
    )
    return 0


def pursuit_blocked(made: Made, path, lhd: LhdCfg) -> str:
    """Why the pure-pursuit controller cannot drive ``made``'s route from its start to its
    goal without contact ('' when it can): the route's drivable path (its junction corners as
    arcs of 1.3 times the machine's turning radius at 30 degrees), full model."""
    from lhd_mujoco.studies.route_drive import drive_route

    sc = made.scenario
    xy = path.drivable_xy(radius=1.3 * lhd.turning_radius(math.radians(30.0)))
    a = int(np.argmin(np.linalg.norm(xy - sc.start[:2], axis=1)))
    b = int(np.argmin(np.linalg.norm(xy - sc.goal[:2], axis=1)))
    if b <= a + 4:
        return "the goal is not ahead of the start along the route"
    length = float(np.linalg.norm(np.diff(xy[a : b + 1], axis=0), axis=1).sum())
    rep = drive_route(
        sc.tunnel, xy[a : b + 1], 1.6, lhd=lhd, z=float(sc.start[2]), max_time=2.5 * length / 1.6
    )
    if rep.crash_steps or rep.progress < rep.route_length - 1.0:
        return (
            f"pure pursuit touches the tunnel ({rep.crash_steps} steps) or stops short "
            f"({rep.progress:.1f} of {rep.route_length:.1f} m)"
        )
    return ""


def _routes(args: argparse.Namespace) -> int:
    """Every route from a drift end to another through 1..N junctions, one TOML each."""
    import shutil
    import tempfile

    from lhd_mujoco.tunnel.topology import RouteGraph

    if args.min_junctions < 0 or args.max_junctions < args.min_junctions:
        return _fail(
            "routes",
            f"--min-junctions {args.min_junctions} / --max-junctions "
            f"{args.max_junctions}: need 0 <= min <= max",
        )
    try:
        margin = _margin(args)
        lhd = machine_config(args.machine)
        spec, folder = _tunnel_spec(args.meshdir)
        graph = RouteGraph.load(folder / "route.json")
    except ValueError as e:
        return _fail("routes", str(e))
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        return _fail("routes", f"{out}: exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    placer, written, skipped = None, [], []
    try:
        for a, b in itertools.permutations(sorted(graph.ends()), 2):
            path = graph.path(a, b)
            junctions = [n for n in path.nodes if graph.nodes[n].kind == "junction"]
            if not args.min_junctions <= len(junctions) <= args.max_junctions:
                continue
            try:
                made, placer = make_scenario(
                    spec,
                    folder.name,
                    graph,
                    [a, b],
                    lhd,
                    args.start_s,
                    args.step,
                    placer=placer,
                    margin=margin,
                )
            except ValueError as e:
                skipped.append(f"{a} -> {b}: {e}")
                continue
            if args.drivable:
                why = pursuit_blocked(made, path, lhd)
                if why:
                    skipped.append(f"{a} -> {b}: {why}")
                    continue
            name = f"{folder.name}_{a}_{b}.toml"
            comment = (
                f"Made by `lhd scenario routes {args.meshdir} --machine {args.machine}"
                f"{_routes_flags(args)}{_margin_flags(margin)}`: route "
                f"{made.route_length:.1f} m through nodes {made.route_nodes} "
                f"({len(junctions)} junction(s)); the machine starts clear {made.start_s:g} m "
                f"from node {a}, and {margin_text(margin)}."
            )
            (tmp / name).write_text(scenario_toml(made.cfg, comment))
            written.append((name, made))
        if not written:
            raise ValueError(
                f"{args.meshdir}: no route between drift ends passes {args.min_junctions}-"
                f"{args.max_junctions} junctions with a clear start"
                + (f" ({'; '.join(skipped)})" if skipped else "")
            )
        out.mkdir(exist_ok=True)
        for name, _ in written:
            (tmp / name).replace(out / name)
    except ValueError as e:
        return _fail("routes", str(e))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for name, made in written:
        print(
            f"lhd scenario routes: {out / name}: {made.route_length:.1f} m, nodes "
            f"{made.route_nodes}, start {made.start_s:g} m from node {made.route_nodes[0]}"
        )
    for line in skipped:
        print(f"lhd scenario routes: skipped {line}")
    print(f"lhd scenario routes: {len(written)} scenario(s) in {out}, {len(skipped)} skipped")
    return 0


def clear_intervals(
    placer: Placer, step: float = 1.0, margin: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Distances along the route [m] and whether the machine facing along it stands clear
    (with ``margin``: around it too, :meth:`Placer.around`)."""
    route = placer.scenario.route
    s = np.arange(0.0, route.length + 1e-9, step)
    ok = np.array([not placer.along_route(float(v), margin).touching for v in s])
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
        margin = _margin(args)
        placer = Placer(scenario, machine_config(args.machine))
        start = placer.around(scenario.start[:2], scenario.start_yaw, scenario.start[2], margin)
        s, ok = clear_intervals(placer, args.step, margin)
    except ValueError as e:
        return _fail("check", str(e))
    print(
        f"lhd scenario check: {args.file}: route {scenario.route.length:.1f} m; the start "
        f"({scenario.start[0]:.1f}, {scenario.start[1]:.1f}) is "
        + ("clear" if not start.touching else f"NOT clear ({start.describe()})")
        + f", {margin_text(margin)}"
    )
    print(f"  clear placements facing along the route (every {args.step:g} m), the same margin:")
    for a, b in _runs(s, ok):
        p = scenario.route.position(a)
        print(f"    s = {a:5.1f} .. {b:5.1f} m  (from ({p[0]:.1f}, {p[1]:.1f}))")
    print(f"  {int(ok.sum())} of {len(ok)} placements clear")
    return 1 if start.touching else 0


def _margin_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--margin",
        type=float,
        default=START_MARGIN[0],
        help="the machine clear this far to either side of the start too [m]",
    )
    parser.add_argument(
        "--yaw-margin",
        type=float,
        default=START_MARGIN[1],
        help="and turned this far either way at the start [deg]",
    )


def _margin(args: argparse.Namespace) -> tuple[float, float]:
    if args.margin < 0 or args.yaw_margin < 0:
        raise ValueError(f"--margin {args.margin:g} / --yaw-margin {args.yaw_margin:g}: need >= 0")
    return (args.margin, args.yaw_margin)


#: ``routes``: the defaults of its numeric flags (the parser's, and what its "Made by" leaves out).
ROUTES_DEFAULTS = {"--min-junctions": 1, "--max-junctions": 2, "--start-s": 4.0, "--step": 0.5}


def _routes_flags(args: argparse.Namespace) -> str:
    """The ``routes`` flags other than the machine and the margin that differ from their
    defaults, as given on the command line ('' for none)."""
    out = ""
    for flag, default in ROUTES_DEFAULTS.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if value != default:
            out += f" {flag} {value:g}"
    return out + (" --drivable" if args.drivable else "")


def _margin_flags(margin: tuple[float, float]) -> str:
    """The command-line flags that give ``margin`` ('' for the default)."""
    if margin == START_MARGIN:
        return ""
    return f" --margin {margin[0]:g} --yaw-margin {margin[1]:g}"


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    sc = subparsers.add_parser("scenario", help="make and check scenarios on a route graph")
    sub = sc.add_subparsers(dest="scenario_command", required=True, metavar="COMMAND")
    new = sub.add_parser(
        "new",
        help="a scenario from node N to node M (via K ...) with a start where the machine is clear",
    )
    new.add_argument(
        "meshdir", help="an imported tunnel folder (meshes/<id>), scan:<file> or synthetic:<name>"
    )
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
    _margin_arguments(new)
    new.add_argument("--goal-back", type=float, default=4.0, help="goal this far before M [m]")
    new.add_argument("--max-steps", type=int, default=0, help="step limit (default from length)")
    new.add_argument("--description", default="")
    new.add_argument("-o", "--output", required=True, help="the scenario TOML to write")
    new.set_defaults(func=_new)
    rts = sub.add_parser(
        "routes",
        help="every route between two drift ends through 1..N junctions, one scenario each",
    )
    rts.add_argument(
        "meshdir", help="an imported tunnel folder (meshes/<id>), scan:<file> or synthetic:<name>"
    )
    rts.add_argument("--machine", default="lhd", help="machine class (as for `new`)")
    d = ROUTES_DEFAULTS
    rts.add_argument("--min-junctions", type=int, default=d["--min-junctions"])
    rts.add_argument("--max-junctions", type=int, default=d["--max-junctions"])
    rts.add_argument("--start-s", type=float, default=d["--start-s"], help="first start tried [m]")
    rts.add_argument("--step", type=float, default=d["--step"], help="start search step [m]")
    _margin_arguments(rts)
    rts.add_argument(
        "--drivable",
        action="store_true",
        help="keep only routes the pure-pursuit controller drives to the goal without contact",
    )
    rts.add_argument("-o", "--output", required=True, help="the folder to write the TOMLs to")
    rts.set_defaults(func=_routes)
    chk = sub.add_parser("check", help="whether a scenario's start is clear; clear placements")
    chk.add_argument("file", help="a scenario TOML or a bundled name")
    chk.add_argument("--machine", default="lhd")
    chk.add_argument("--step", type=float, default=1.0, help="placement spacing [m]")
    _margin_arguments(chk)
    chk.set_defaults(func=_check)

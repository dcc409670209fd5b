"""``lhd tunnel ...``: import a scan, generate a synthetic scan, render an imported tunnel.

The project's command line calls :func:`add_commands` with its subparsers. Every command
returns an exit code: 0 done, 1 imported but a quality check failed (see the printed figures),
2 bad input (one line ``lhd tunnel <command>: error: <file>: <problem>`` on stderr; nothing is
left behind).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lhd_mujoco import paths
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import UNIT_SCALES, load_params, parse_assignment


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tunnel import|synth|render|info`` under the given subparsers."""
    tunnel = subparsers.add_parser(
        "tunnel",
        help="import a laser scan as a drivable MuJoCo tunnel; synthetic scans; renders",
        description="Tunnel import: from a laser scan to a drivable MuJoCo tunnel.",
    )
    sub = tunnel.add_subparsers(dest="tunnel_command", required=True, metavar="COMMAND")

    imp = sub.add_parser(
        "import",
        help="import a scan (PLY, PCD, XYZ/PTS/TXT, LAS/LAZ) into meshes/<id>/",
        description="Import a scan into meshes/<id>/: tunnel.xml, hulls, visual mesh, "
        "route.json, manifest.json (with the quality figures). Reuses an earlier import of "
        "the same scan bytes and parameters.",
    )
    imp.add_argument("scan", type=Path, help="the scan file")
    imp.add_argument(
        "-o", "--out", type=Path, default=None, help="output folder (default meshes/<scan stem>)"
    )
    imp.add_argument(
        "--units", choices=sorted(UNIT_SCALES), default=None, help="units of the scan (default m)"
    )
    imp.add_argument(
        "--preset",
        default=None,
        help="parameter preset: a name in configs/tunnels/ or a TOML file (overrides only)",
    )
    imp.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one parameter, e.g. --set decompose.tolerance=0.06 (repeatable)",
    )
    imp.add_argument(
        "--up",
        choices=("x", "y", "z"),
        default=None,
        help="the scan's axis that points up (default z; the scan is turned to z up)",
    )
    imp.add_argument("--tolerance", type=float, default=None, help="hull tolerance [m]")
    imp.add_argument("--voxel", type=float, default=None, help="surface grid cell [m]")
    imp.add_argument(
        "--decomposer", choices=("shell", "coacd"), default=None, help="convex decomposition"
    )
    imp.add_argument("--workers", type=int, default=None, help="processes (0: one per core)")
    imp.add_argument("--force", action="store_true", help="import again even if cached")
    imp.add_argument(
        "--machine",
        action="append",
        default=[],
        help="machine class whose clearance is checked (a preset; repeatable, the first one's "
        "figures head the summary; default: every class)",
    )
    imp.add_argument(
        "--strict",
        action="store_true",
        help="a failed quality check is an error (exit 2, nothing written)",
    )
    imp.add_argument("--render", action="store_true", help="also write the PNG views")
    imp.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    imp.set_defaults(func=cmd_import)

    syn = sub.add_parser(
        "synth",
        help="write a synthetic scan of one of the paper's scenes",
        description="Write a deterministic synthetic handheld-LiDAR scan (PLY) of a scene: "
        "straight (Fig. 6), intersection (Figs. 7, 10), network (Fig. 11).",
    )
    syn.add_argument("name", help="straight, intersection or network")
    syn.add_argument(
        "-o", "--out", type=Path, default=None, help="output file (default data/scans/NAME.ply)"
    )
    syn.set_defaults(func=cmd_synth)

    ren = sub.add_parser(
        "render",
        help="PNG top and perspective views of an imported tunnel with its route graph",
    )
    ren.add_argument("mesh_dir", type=Path, help="an imported tunnel folder (meshes/<id>)")
    ren.add_argument(
        "-o", "--out", type=Path, default=None, help="folder for the PNGs (default MESH_DIR)"
    )
    ren.set_defaults(func=cmd_render)

    info = sub.add_parser("info", help="print an imported tunnel's figures from its manifest")
    info.add_argument("mesh_dir", type=Path, help="an imported tunnel folder (meshes/<id>)")
    info.add_argument("--json", action="store_true", help="print the whole manifest")
    info.set_defaults(func=cmd_info)


def _error(command: str, err: TunnelImportError) -> int:
    print(f"lhd tunnel {command}: error: {err}", file=sys.stderr)
    return 2


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    over: dict[str, Any] = {}

    def put(section: str, key: str, value: Any) -> None:
        over.setdefault(section, {})[key] = value

    for text in args.assignments:
        for section, kv in parse_assignment(text).items():
            for key, value in kv.items():
                put(section, key, value)
    if args.units is not None:
        put("load", "units", args.units)
    if args.up is not None:
        put("load", "up_axis", args.up)
    if args.tolerance is not None:
        put("decompose", "tolerance", args.tolerance)
    if args.voxel is not None:
        put("surface", "voxel", args.voxel)
    if args.decomposer is not None:
        put("decompose", "method", args.decomposer)
    if args.workers is not None:
        put("decompose", "workers", args.workers)
    return over


def cmd_import(args: argparse.Namespace) -> int:
    """``lhd tunnel import``."""
    from lhd_mujoco.tunnel.pipeline import import_tunnel

    machines = None
    if args.machine:
        from lhd_mujoco.machine.presets import machine

        try:
            machines = {name: machine(name) for name in args.machine}
        except ValueError as err:
            print(f"lhd tunnel import: error: --machine: {err}", file=sys.stderr)
            return 2
    try:
        params = import_params(load_params(args.preset, _overrides(args)), machines)
        result = import_tunnel(
            args.scan,
            args.out,
            params=params,
            progress=not args.quiet,
            force=args.force,
            strict=args.strict,
        )
    except TunnelImportError as err:
        return _error("import", err)
    print(summary(result.manifest, result.out_dir, result.cached))
    if args.render:
        from lhd_mujoco.viz.tunnel_views import render

        try:
            for png in render(result.out_dir):
                print(f"  view: {png}")
        except TunnelImportError as err:
            return _error("import", err)
    return 0 if result.quality_passed else 1


def summary(manifest: dict[str, Any], out_dir: Path, cached: bool = False) -> str:
    """A few lines for people: where, how long, the graph, hull count and the figures."""
    q = manifest.get("quality", {})
    fid, leaks, clear = q.get("fidelity", {}), q.get("leaks", {}), q.get("clearance", {})
    rg = manifest.get("route_graph", {})

    def mark(ok: Any) -> str:
        return "PASS" if ok else "FAIL"

    when = "cached" if cached else f"{manifest.get('total_seconds', 0):.1f} s"
    lines = [
        f"tunnel {manifest.get('id')!r} -> {out_dir} ({when})",
        f"  route graph: {rg.get('junctions')} junction(s), {rg.get('ends')} end(s), "
        f"{rg.get('edges')} drift(s), {rg.get('length_m')} m of centre line",
        f"  hulls: {manifest.get('counts', {}).get('hulls')}, visual triangles: "
        f"{manifest.get('counts', {}).get('visual_triangles')}",
        f"  fidelity: median {fid.get('median')} m, p95 {fid.get('p95')} m over "
        f"{fid.get('rays')} rays (limits {fid.get('limit_median')} / {fid.get('limit_p95')})"
        f"  {mark(fid.get('pass'))}",
        f"  leaks: {leaks.get('leaking')} of {leaks.get('rays')} rays, "
        f"{leaks.get('ends_closed')}/{leaks.get('ends')} ends closed  {mark(leaks.get('pass'))}",
    ]
    for name, v in clear.get("vehicles", {}).items():
        lines.append(
            f"  clearance ({name}, {v['vehicle']['width']} m wide): fits along {v['fits_m']} m, "
            f"too narrow along {v['too_narrow_m']} m; {v['placements']} placements, "
            f"{v['touching']} touching, min {v['min_clearance']} m  {mark(v['touching'] == 0)}"
        )
    if not clear.get("vehicles"):
        lines.append(f"  clearance: {clear.get('note', 'not checked')}")
    clutter = manifest.get("floor", {}).get("clutter", [])
    if clutter:
        tall = max(clutter, key=lambda c: c["height"])
        lines.append(
            f"  floor clutter left standing (not flattened): {len(clutter)}, the largest "
            f"{clutter[0]['area_m2']} m^2 at {tuple(clutter[0]['xyz'])}, the tallest "
            f"{tall['height']} m at {tuple(tall['xyz'])} (manifest floor.clutter)"
        )
    return "\n".join(lines)


def cmd_synth(args: argparse.Namespace) -> int:
    """``lhd tunnel synth``."""
    from lhd_mujoco.tunnel import synth

    if args.name not in synth.LAYOUTS:
        known = ", ".join(synth.SCENE_NAMES)
        return _error("synth", TunnelImportError(args.name, f"unknown scene (known: {known})"))
    out = args.out or paths.SCANS_DIR / f"{args.name}.ply"
    try:
        synth.synthesize(args.name, out)
    except OSError as e:
        return _error("synth", TunnelImportError(out, f"cannot write ({e.strerror})"))
    layout = synth.LAYOUTS[args.name]
    print(f"wrote {out}")
    print(f"  start {layout.start}, junctions {list(layout.junctions)}, goal {layout.goal}")
    for d in layout.drifts:
        print(f"  drift {d.name}: centre {list(d.centre)}, {d.width} m wide, {d.height} m high")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    """``lhd tunnel render``."""
    from lhd_mujoco.viz.tunnel_views import render

    try:
        for png in render(args.mesh_dir, args.out):
            print(f"wrote {png}")
    except TunnelImportError as err:
        return _error("render", err)
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """``lhd tunnel info``."""
    path = args.mesh_dir / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        return _error("info", TunnelImportError(path, "no such file (not an imported tunnel?)"))
    except json.JSONDecodeError as e:
        return _error("info", TunnelImportError(path, f"not valid JSON ({e})"))
    if args.json:
        print(json.dumps(manifest, indent=1))
    else:
        print(summary(manifest, args.mesh_dir))
        for row in manifest.get("steps", []):
            print(f"  step {row['step']}: {row['seconds']} s, peak {row['peak_rss_mb']} MB")
    return 0

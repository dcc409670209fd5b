"""The ``lhd`` command line: tunnel import, simulation, training, evaluation and playback."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lhd_mujoco import paths


def _sim(args: argparse.Namespace) -> int:
    import mujoco

    from lhd_mujoco.drive_demo import drive_route, save_path_png, wall_footprints
    from lhd_mujoco.model.scene import Pose, build_scene
    from lhd_mujoco.tunnel import procedural

    tunnel = procedural.t_junction() if args.tunnel == "t_junction" else procedural.straight_drift()
    route = procedural.route_xy(tunnel)
    print(f"lhd sim: driving the LHD along the {tunnel.name} route ({args.speed:g} m/s cap)")
    report = drive_route(tunnel, route, speed=args.speed)
    print("\n".join("  " + line for line in report.lines()))
    model = build_scene(tunnel, Pose(*tunnel.start))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = Path(args.out) / f"sim_{tunnel.name}.png"
    save_path_png(report, route, wall_footprints(model, data), out)
    print(f"  path picture: {out}")
    ok = (
        report.crash_steps == 0
        and report.warnings == 0
        and report.progress > 0.95 * report.route_length
    )
    return 0 if ok else 1


def _demo(args: argparse.Namespace) -> int:
    args.tunnel, args.speed = "t_junction", 1.6
    return _sim(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lhd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser("sim", help="drive the LHD headless along a route and print measurements")
    sim.add_argument("--tunnel", choices=["t_junction", "straight"], default="t_junction")
    sim.add_argument("--speed", type=float, default=1.6, help="speed cap [m/s]")
    sim.add_argument("--out", default=str(paths.RUNS_DIR / "sim"), help="folder for the PNG")
    sim.set_defaults(func=_sim)

    demo = sub.add_parser("demo", help="the main job on the bundled default scene")
    demo.add_argument("--out", default=str(paths.RUNS_DIR / "demo"), help="output folder")
    demo.set_defaults(func=_demo)

    try:
        from lhd_mujoco.tunnel.cli import add_commands
    except ImportError:  # pragma: no cover - the tunnel tool is optional at import time
        pass
    else:
        add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

"""The ``lhd`` command line: tunnel import, simulation, training, evaluation and playback."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from lhd_mujoco import paths


def _fail(command: str, message: str) -> int:
    print(f"lhd {command}: error: {message}", file=sys.stderr)
    return 2


def _machine(args: argparse.Namespace):
    """The ``--machine`` preset (an :class:`LhdCfg`), or ``None`` when not given."""
    from lhd_mujoco.machine.presets import machine

    return None if getattr(args, "machine", None) is None else machine(args.machine)


def _add_machine(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    from lhd_mujoco.machine.presets import PRESETS

    parser.add_argument(
        "--machine",
        choices=sorted(PRESETS),
        default=default,
        help="the machine class (lhd_mujoco/machine/presets.py; default "
        + (default or "the config's, lhd_14t unless set")
        + ")",
    )


def _sim(args: argparse.Namespace) -> int:
    import mujoco

    from lhd_mujoco.machine.scene import Pose, build_scene
    from lhd_mujoco.studies.route_drive import drive_route
    from lhd_mujoco.tunnel import procedural
    from lhd_mujoco.viz.plots import save_path_png, wall_footprints

    tunnel = procedural.t_junction() if args.tunnel == "t_junction" else procedural.straight_drift()
    route = procedural.route_xy(tunnel)
    lhd = _machine(args)
    print(
        f"lhd sim: driving the {lhd.preset} LHD along the {tunnel.name} route"
        f" ({args.speed:g} m/s cap)"
    )
    report = drive_route(tunnel, route, speed=args.speed, lhd=lhd)
    print("\n".join("  " + line for line in report.lines()))
    model = build_scene(tunnel, Pose(*tunnel.start), lhd)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = Path(args.out) / f"sim_{tunnel.name}.png"
    save_path_png(report, route, wall_footprints(model, data), out)
    print(f"  path picture: {out}")
    ok = report.crash_steps == 0 and report.warnings == 0
    return 0 if ok and report.progress > 0.95 * report.route_length else 1


def _train(args: argparse.Namespace) -> int:
    from lhd_mujoco.learning.experiment import load_experiment
    from lhd_mujoco.learning.train import RunExistsError, train
    from lhd_mujoco.recording.runs import Run, RunLockedError

    root = None
    try:
        if args.resume:
            root = Path(args.resume)
            cfg = Run(root).experiment()
            if args.workers is not None and args.workers != cfg.workers:
                return _fail(
                    "train",
                    f"{root} trains with {cfg.workers} workers; a resumed run keeps its count "
                    "(its rounds of episodes depend on it)",
                )
        else:
            if not args.config:
                return _fail("train", "give --config FILE (or --resume RUN)")
            overrides = list(args.overrides)
            if args.machine:
                overrides.append(f"env.lhd={args.machine}")  # a name, resolved like env.scenario
            if args.workers is not None:
                overrides.append(f"workers={args.workers}")
            cfg = load_experiment(args.config, overrides)
            root = Path(args.out) if args.out else paths.RUNS_DIR / cfg.name
        workers = f"{cfg.workers} worker(s)" if cfg.workers else "a worker per core"
        print(
            f"lhd train: {cfg.name} ({cfg.algorithm}, {cfg.episodes} episodes, seed {cfg.seed}, "
            f"{workers}) -> {root}"
        )
        t0 = time.perf_counter()
        run = train(cfg, root, resume=bool(args.resume), force=args.force, record=args.rerun)
    except (ValueError, FileNotFoundError, RunExistsError, RunLockedError) as e:
        return _fail("train", str(e))
    except OSError as e:  # a full disk, an unwritable folder: one line, no traceback
        return _fail("train", _os_error(e, root))
    except KeyboardInterrupt:
        print("lhd train: interrupted; resume with --resume", file=sys.stderr)
        return 130
    rows = run.rows()
    tail = rows[-20:]
    ok = sum(int(r["success"]) for r in tail)
    print(
        f"lhd train: done in {time.perf_counter() - t0:.0f} s; last {len(tail)} episodes: "
        f"{ok} reached the goal; curve {run.curve}, policy {run.policy} / {run.onnx}"
    )
    return 0


def _os_error(e: OSError, root: Path | None) -> str:
    where = f" ({e.filename})" if e.filename else ""
    what = e.strerror or str(e)
    return f"cannot write the run folder {root}: {what}{where}"


def _eval(args: argparse.Namespace) -> int:
    from lhd_mujoco.learning.evaluate import evaluate

    try:
        report = evaluate(
            Path(args.run),
            episodes=args.episodes,
            record=not args.no_record,
            scenario=args.scenario,
            machine=args.machine,
            unseen=args.unseen,
            env_overrides=tuple(args.overrides),
            with_runs=tuple(Path(r) for r in args.with_runs),
        )
    except (ValueError, FileNotFoundError) as e:
        return _fail("eval", str(e))
    print("\n".join(report.lines()))
    print()
    print(report.table())
    print(f"\nwritten: {report.folder}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    if args.mujoco:
        from lhd_mujoco.viewer import replay_in_viewer

        if args.episode is None:
            return _fail("replay", "--mujoco needs RUN and EPISODE")
        try:
            replay_in_viewer(Path(args.target), int(args.episode), eval_episodes=args.eval)
        except (ValueError, KeyError, FileNotFoundError) as e:
            return _fail("replay", str(e))
        return 0
    from lhd_mujoco.recording.playback import open_in_rerun

    try:
        return open_in_rerun(Path(args.target))
    except (ValueError, FileNotFoundError) as e:
        return _fail("replay", str(e))


def _drive(args: argparse.Namespace) -> int:
    from lhd_mujoco.envs.rewards import reward_config
    from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
    from lhd_mujoco.viewer import drive

    try:
        env = LhdTunnelEnv(
            scenario=args.scenario,
            action_set=args.action_set,
            reward=reward_config(args.reward),
            lhd=_machine(args),
            render_mode="human",
        )
    except ValueError as e:
        return _fail("drive", str(e))
    saved = drive(env, Path(args.out), seed=args.seed)
    print(f"lhd drive: {len(saved)} episode(s) saved in {Path(args.out) / 'episodes'}")
    return 0


def _experiment(args: argparse.Namespace) -> int:
    from lhd_mujoco.cli.experiment import learner_main, network_main, routes_main
    from lhd_mujoco.cli.experiment import main as paper
    from lhd_mujoco.recording.runs import RunLockedError

    studies = {
        "paper": paper,
        "network": network_main,
        "routes": routes_main,
        "learner": learner_main,
    }
    if args.which not in studies:
        return _fail("experiment", f"unknown experiment {args.which!r} ({', '.join(studies)})")
    out = (
        Path(args.out)
        if args.out
        else (paths.RUNS_DIR / f"{args.which}-quick" if args.quick else paths.REPO_DIR / "docs")
    )
    seeds = {} if args.seeds is None else {"seeds": args.seeds}
    try:
        studies[args.which](out, quick=args.quick, jobs=args.jobs, ray_address=args.ray, **seeds)
    except (ValueError, FileNotFoundError, RunLockedError) as e:
        return _fail("experiment", str(e))
    except OSError as e:
        return _fail(
            "experiment", f"{e.strerror or e}" + (f" ({e.filename})" if e.filename else "")
        )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from lhd_mujoco.studies.demo import run_demo

    return run_demo(Path(args.out), experiment=args.experiment, episodes=args.episodes)


def _scene_export(args: argparse.Namespace) -> int:
    """``lhd scene export``: the composed scene (machine at the start, tunnel, radar) as MJCF."""
    from lhd_mujoco.config import EnvCfg, SimCfg
    from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
    from lhd_mujoco.machine.scene import scene_spec, scene_xml
    from lhd_mujoco.util.atomic import atomic_write_text

    try:
        cfg = EnvCfg(scenario=scenario_config(args.scenario), lhd=_machine(args))
        scenario = resolve_scenario(cfg.scenario)
        spec = scene_spec(
            scenario.tunnel,
            scenario.start_pose(cfg.lhd),
            cfg.lhd,
            cfg.radar,
            SimCfg(radar_sensors=True),  # the radar's rays show in MuJoCo's viewer
        )
        xml = scene_xml(spec, scenario.tunnel)
    except (ValueError, FileNotFoundError) as e:
        return _fail("scene export", str(e))
    out = atomic_write_text(args.output, xml)
    print(f"lhd scene export: {out} (python -m mujoco.viewer --mjcf {out})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lhd", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser(
        "demo", help="the main job: build the intersection, train TCB-DQN, evaluate, record"
    )
    demo.add_argument("--out", default=str(paths.RUNS_DIR / "demo"), help="output folder")
    demo.add_argument("--experiment", default="tcb_dqn_intersection")
    demo.add_argument("--episodes", type=int, default=None, help="override the episode count")
    demo.set_defaults(func=_demo)

    scene = sub.add_parser("scene", help="the composed scene of a scenario")
    scene_sub = scene.add_subparsers(dest="scene_command", required=True, metavar="COMMAND")
    export = scene_sub.add_parser(
        "export", help="write the scene (machine, tunnel, radar) as one MJCF file"
    )
    export.add_argument("--scenario", required=True, help="a bundled name or a TOML file")
    export.add_argument("-o", "--output", required=True, help="the MJCF file to write")
    _add_machine(export, "lhd_14t")
    export.set_defaults(func=_scene_export)

    sim = sub.add_parser("sim", help="drive the LHD headless along a route and print measurements")
    sim.add_argument("--tunnel", choices=["t_junction", "straight"], default="t_junction")
    sim.add_argument("--speed", type=float, default=1.6, help="speed cap [m/s]")
    sim.add_argument("--out", default=str(paths.RUNS_DIR / "sim"), help="folder for the PNG")
    _add_machine(sim, "lhd_14t")
    sim.set_defaults(func=_sim)

    tr = sub.add_parser("train", help="train DQN or TCB-DQN headless")
    tr.add_argument("--config", help="experiment TOML (configs/experiments/*.toml) or its name")
    tr.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="config overrides, e.g. episodes=50 dqn.hidden=20 env.reward=eq10",
    )
    tr.add_argument("--out", help="run folder (default runs/<name>)")
    tr.add_argument("--resume", metavar="RUN", help="continue the run in this folder")
    tr.add_argument("--force", action="store_true", help="replace an existing run folder")
    tr.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="environment processes: 1 = the learner acts and learns online in one process "
        "(the paper's DQN); N > 1 = rounds of N episodes in parallel; 0 = one per core "
        "(default: the config's workers, 0)",
    )
    _add_machine(tr)
    tr.add_argument(
        "--rerun",
        default=None,
        choices=["file", "none", "spawn", "connect"],
        help="where the recording goes (default: the config's record)",
    )
    tr.set_defaults(func=_train)

    ev = sub.add_parser("eval", help="run a trained policy greedily and report")
    ev.add_argument("run", help="run folder (runs/<name>)")
    ev.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="evaluate under other environment settings than the run's (env keys without the "
        "env. prefix), e.g. start_noise=0 radar.noise=0",
    )
    ev.add_argument(
        "--episodes", type=int, default=None, help="default 10 (1 per route of a folder)"
    )
    ev.add_argument("--no-record", action="store_true", help="no eval.rrd recording")
    ev.add_argument(
        "--with",
        dest="with_runs",
        action="append",
        default=[],
        metavar="RUN",
        help="another finished run of the same states and actions (repeatable): the runs' "
        "Q-networks decide together, the greedy action of their mean Q-values",
    )
    ev.add_argument(
        "--scenario",
        help="run the policy on another scenario (a bundled name or a TOML file) or a folder of "
        "them (a route set, `lhd scenario routes`) -> eval_<name>/",
    )
    ev.add_argument(
        "--unseen",
        action="store_true",
        help="with a folder of routes: only those the run did not train on -> eval_<name>_unseen/",
    )
    _add_machine(ev)  # another machine class than the run trained with -> eval[_<scenario>]_<name>/
    ev.set_defaults(func=_eval)

    rp = sub.add_parser("replay", help="open a recording in rerun, or re-simulate an episode")
    rp.add_argument(
        "target",
        help="a .rrd file or a run folder (every part of its training recording, a killed run's"
        " too); with --mujoco a run folder",
    )
    rp.add_argument("episode", nargs="?", help="with --mujoco: the episode number")
    rp.add_argument("--mujoco", action="store_true", help="re-simulate in the MuJoCo viewer")
    rp.add_argument("--eval", action="store_true", help="with --mujoco: an evaluation episode")
    rp.set_defaults(func=_replay)

    ex = sub.add_parser(
        "experiment",
        help="reproduce the paper's experiments (paper: docs/results.md), TCB-DQN told its "
        "route on the network (network: docs/network_dispatch.md), one policy for any route "
        "(routes: docs/any_route.md) or the far-sighted learner preset on the intersection "
        "(learner: docs/learner.md)",
    )
    ex.add_argument("which", choices=["paper", "network", "routes", "learner"])
    ex.add_argument("--quick", action="store_true", help="one seed, a few episodes")
    ex.add_argument("--seeds", type=int, default=None, help="default 5 (routes: 3)")
    ex.add_argument("--jobs", type=int, default=None, help="local processes (default: all cores)")
    ex.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on a Ray cluster: auto, ray://HOST:PORT or local (pip install -e .[test,ray])",
    )
    ex.add_argument(
        "--out", help="report folder (default docs/, or runs/<which>-quick with --quick)"
    )
    ex.set_defaults(func=_experiment)

    dr = sub.add_parser("drive", help="drive the LHD with the keyboard in the MuJoCo viewer")
    dr.add_argument("--scenario", default="intersection")
    dr.add_argument("--action-set", default="dqn", choices=["dqn", "tcb", "rich"])
    dr.add_argument("--reward", default="eq8")
    dr.add_argument("--seed", type=int, default=0)
    dr.add_argument("--out", default=str(paths.RUNS_DIR / "manual"))
    _add_machine(dr, "lhd_14t")
    dr.set_defaults(func=_drive)

    from lhd_mujoco.cli.scenario import add_commands as add_scenario_commands

    add_scenario_commands(sub)
    try:
        from lhd_mujoco.cli.tunnel import add_commands
    except ImportError:  # the tunnel tool lands separately
        pass
    else:
        add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    # KEY=VALUE overrides after options that follow another positional (``lhd eval RUN
    # --scenario DIR start_noise=0``): argparse gives the overrides' slot away with RUN's
    if extra and hasattr(args, "overrides") and all(_is_override(e) for e in extra):
        args.overrides = [*args.overrides, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    return int(args.func(args) or 0)


def _is_override(text: str) -> bool:
    return "=" in text and not text.startswith("-")


if __name__ == "__main__":
    sys.exit(main())

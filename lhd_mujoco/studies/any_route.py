"""``lhd experiment routes``: one TCB-DQN policy for any route (``tcb_dqn_any_route.toml``),
several seeds in parallel, each driven greedily on routes of the mine map it never trained
on, written up in ``docs/any_route.md`` with a figure and ``any_route.json``.

Per seed: goals per 500 training episodes and in the last 100; the final greedy policy on the
unseen routes of the mine map (``lhd eval RUN --scenario configs/routes/jinchuan_mine_map
--unseen start_noise=0 start_yaw_noise=0``, one episode a route from its start, with the
config's radar noise; once more with the training's start noise) and on the synthetic routes
it trained on. Beside them, what the TCB decisions can reach at all on the same routes: a
scripted agent that decides as pure pursuit would (:func:`scripted_drive`).
"""

from __future__ import annotations

import collections
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco import paths
from lhd_mujoco.config import ExperimentCfg
from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.envs.scenario import resolve_scenario, route_configs
from lhd_mujoco.learning.demonstrations import ROUTE_SETS, ScriptedRouteAgent
from lhd_mujoco.learning.evaluate import evaluate
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.studies.paper import RunSpec, load_rows, seeds_provenance
from lhd_mujoco.tunnel.topology import RouteGraph
from lhd_mujoco.util.atomic import atomic_write_json, atomic_write_text

EXPERIMENT = "tcb_dqn_any_route"
#: The routes it is judged on: every route between the mine map's drift ends.
EVAL_ROUTES = "configs/routes/jinchuan_mine_map"
#: The synthetic route sets it trains on (reported as seen routes).
TRAINED_SETS = ("configs/routes/intersection", "configs/routes/network")
BLOCK = 500  # episodes per column of the per-block counts
#: The greedy drives start where each route's scenario says (the training's start noise is a
#: randomisation, not part of the route); the radar noise stays (a property of the sensor).
EXACT_START = ("start_noise=0", "start_yaw_noise=0")
DRIVES = ("unseen", "unseen_start_noise", "seen_synthetic")  # the greedy drives of a seed
OUTCOME_COLOURS = {"goal": "tab:green", "crash": "tab:red", "time out": "tab:orange"}


def plan_runs(seeds: int, episodes: int) -> list[RunSpec]:
    over = (f"episodes={episodes}",)
    if episodes < load_experiment(EXPERIMENT).demo_episodes:  # quick mode: as few scripted
        over += (f"demo_episodes={episodes}",)
    return [RunSpec("routes", "any", EXPERIMENT, over, seed) for seed in range(seeds)]


def scripted_drive(cfg: ExperimentCfg, log: Callable[[str], None] | None = None) -> list[dict]:
    """What the route-conditioned TCB's decisions can reach at all: every route of
    ``cfg.env.routes`` once, from its start (no start noise), driven by
    :class:`~lhd_mujoco.learning.demonstrations.ScriptedRouteAgent` with the experiment's
    wall-follower, hand-over and radar (its noise too). A route it does not drive is one the
    learner cannot be asked to drive with these actions. Returns each route's ``route``,
    ``outcome`` and where the front axle ended (``xy`` [m])."""
    if cfg.env.action_set not in ROUTE_SETS or not cfg.env.routes:
        raise ValueError(f"{cfg.name}: needs env.action_set in {ROUTE_SETS} and env.routes")
    env_cfg = dataclasses.replace(cfg.env, route_draw="cycle", start_noise=0.0, start_yaw_noise=0.0)
    env = make_env(env_cfg, cfg.algorithm)
    agent = ScriptedRouteAgent(env)
    out = []
    for seed in range(len(env_cfg.routes)):  # cycle: route `seed`
        ep = rollout(env, agent, seed)
        lhd = inner(env)
        outcome = "goal" if ep.success else "crash" if ep.crashed else "time out"
        xy = [round(float(v), 1) for v in lhd.front_axle()]
        out.append({"route": lhd.scenario.cfg.description, "outcome": outcome, "xy": xy})
        if log is not None and outcome != "goal":
            log(f"  scripted: {out[-1]['route']}: {outcome} at ({xy[0]}, {xy[1]})")
    env.close()
    return out


def _outcome(e: dict[str, Any]) -> str:
    return "goal" if e["success"] else "crash" if e["crash"] else "time out"


def _greedy(
    root: Path, scenario: str, unseen: bool = False, overrides: tuple[str, ...] = ()
) -> list[dict[str, Any]]:
    report = evaluate(
        root,
        record=False,
        progress=False,
        scenario=scenario,
        unseen=unseen,
        env_overrides=overrides,
    )
    assert report.folder is not None
    episodes = report.folder / "episodes"
    return [
        {
            "route": e["route"],
            "outcome": _outcome(e),
            "progress_m": round(float(e["progress"]), 1),
            "path": EpisodeLog.load(episodes / f"episode_{e['episode']:05d}.json").path(),
        }
        for e in report.episodes
    ]


def seed_summary(root: Path, seed: int) -> dict[str, Any]:
    """One seed's training figures and greedy drives (see the module docstring)."""
    rows = load_rows(str(root))
    goal = rows["success"].astype(bool)
    n = len(goal)
    folder = str(paths.REPO_DIR / EVAL_ROUTES)
    mine = _greedy(root, folder, unseen=True, overrides=EXACT_START)
    noisy = _greedy(root, folder, unseen=True)
    seen = [
        d
        for s in TRAINED_SETS
        for d in _greedy(root, str(paths.REPO_DIR / s), overrides=EXACT_START)
    ]
    return {
        "seed": seed,
        "episodes": n,
        f"goals_per_{BLOCK}": [int(goal[k : k + BLOCK].sum()) for k in range(0, n, BLOCK)],
        "goals_last100": int(goal[-100:].sum()),
        "wall_s": float(rows["wall_time"].sum()) if n else 0.0,
        "unseen": mine,
        "unseen_start_noise": noisy,
        "seen_synthetic": seen,
        "trained_routes": len(Run(root).experiment().env.routes),
    }


def demonstrations_line(cfg: ExperimentCfg) -> str:
    """The report's sentence on the runs' demonstrations (``demo_episodes``)."""
    d = cfg.dqn
    if d.demo_fraction > 0:
        how = (
            f"kept for the whole run as its demonstrations (DQfD: {d.demo_fraction:g} of every "
            f"batch drawn from them, large-margin loss {d.demo_margin:g} weighed "
            f"{d.demo_weight:g}, {d.demo_pretrain} learning steps on them before the first "
            "episode; only the episodes that reached the goal)"
        )
    else:
        how = "stored in the replay memory as the learner's own"
    return (
        f"Before training, {cfg.demo_episodes} episodes of the scripted agent on the training "
        f"routes, {how}.\n"
    )


def write_report(
    results: list[dict[str, Any]],
    out: Path,
    runtime: float,
    command: str,
    where: str,
    quick: bool,
    log: Callable[[str], None] = print,
) -> Path:
    """``out/any_route.md``, ``out/any_route.json`` and ``out/figures/any_route.png`` from
    the finished runs ``results``."""
    per_seed = [seed_summary(Path(r["root"]), r["spec"].seed) for r in results]
    cfg = Run(Path(results[0]["root"])).experiment()  # the runs' config, as they trained
    unseen_cfgs = [
        r for r in route_configs([str(paths.REPO_DIR / EVAL_ROUTES)]) if r not in cfg.env.routes
    ]
    log(f"  scripted agent on the {len(unseen_cfgs)} unseen routes")
    scripted = scripted_drive(
        dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, routes=tuple(unseen_cfgs))), log
    )
    scripted_by = {s["route"]: s["outcome"] for s in scripted}
    n_unseen = len(unseen_cfgs)
    episodes = max(s["episodes"] for s in per_seed)

    def count(drives: list[dict], outcome: str = "goal") -> int:
        return sum(d["outcome"] == outcome for d in drives)

    md = ["# One TCB-DQN policy for any route: routes of the mine map it never drove\n"]
    md.append(
        seeds_provenance(
            command,
            quick,
            len(per_seed),
            EXPERIMENT,
            f"{episodes} episodes each on {per_seed[0]['trained_routes']} routes",
            where,
            sum(s["wall_s"] for s in per_seed),
            runtime,
        )
    )
    md.append(
        f"Judged on the {n_unseen} routes of `{EVAL_ROUTES}` it did not train on (`lhd eval "
        f"RUN --scenario {EVAL_ROUTES} --unseen {' '.join(EXACT_START)}`: one greedy episode "
        "a route from the route's start, with the config's radar noise; and once more with "
        "the training's start noise as well, without those overrides). The scripted agent "
        "decides as pure pursuit would where the TCB gives control, from the same starts: "
        f"what these actions can reach at all; it drives {count(scripted)} of the "
        f"{n_unseen}.\n"
    )
    if cfg.demo_episodes:
        md.append(demonstrations_line(cfg))
    head = f"| seed | goals per {BLOCK} training episodes | goals in the last 100 | unseen "
    head += "mine-map routes at the goal | crashes | the same with start noise | trained "
    head += "synthetic routes at the goal |"
    md += [head, "|---" * 7 + "|"]
    for s in per_seed:
        u, k, v = s["unseen"], s["seen_synthetic"], s["unseen_start_noise"]
        cells = [
            str(s["seed"]),
            " ".join(str(v) for v in s[f"goals_per_{BLOCK}"]),
            str(s["goals_last100"]),
            f"{count(u)} of {len(u)} ({100 * count(u) / max(1, len(u)):.0f} %)",
            str(count(u, "crash")),
            f"{count(v)} of {len(v)}",
            f"{count(k)} of {len(k)}",
        ]
        md.append("| " + " | ".join(cells) + " |")
    md.append("")
    md.append("Per unseen route (G goal, C crash, T time out):\n")
    md += ["| route | scripted | " + " | ".join(f"seed {s['seed']}" for s in per_seed) + " |"]
    md.append("|---" * (2 + len(per_seed)) + "|")
    letter = {"goal": "G", "crash": "C", "time out": "T"}
    drives = [{d["route"]: d for d in s["unseen"]} for s in per_seed]
    for c in unseen_cfgs:
        cells = [c.description, letter[scripted_by[c.description]]]
        for by_route in drives:
            d = by_route[c.description]
            cells.append(f"{letter[d['outcome']]} ({d['progress_m']:.0f} m)")
        md.append("| " + " | ".join(cells) + " |")
    md.append("")
    md.append("![unseen routes driven](figures/any_route.png)\n")
    _figure(per_seed, out / "figures" / "any_route.png")
    data = {
        "experiment": EXPERIMENT,
        "eval_routes": EVAL_ROUTES,
        "scripted": scripted,
        "seeds": [
            {
                **{k: v for k, v in s.items() if k not in DRIVES},
                **{
                    name: [{k: v for k, v in d.items() if k != "path"} for d in s[name]]
                    for name in DRIVES
                },
            }
            for s in per_seed
        ],
    }
    atomic_write_json(out / "any_route.json", data, indent=1)
    path = atomic_write_text(out / "any_route.md", "\n".join(md) + "\n")
    if refresh_results(out):
        log(f"  {out / 'results.md'}: its section of this study refreshed")
    rates = ", ".join(f"{count(s['unseen'])}/{len(s['unseen'])}" for s in per_seed)
    log(f"  unseen mine-map routes at the goal per seed: {rates}; scripted {count(scripted)}")
    return path


def _figure(per_seed: list[dict[str, Any]], path: Path) -> None:
    """The mine map's route graph and each seed's greedy drives of the unseen routes,
    coloured by outcome (one panel a seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = resolve_scenario(route_configs([str(paths.REPO_DIR / EVAL_ROUTES)])[0])
    graph = RouteGraph.load(Path(first.tunnel).parent / "route.json")
    n = len(per_seed)
    fig, axes = plt.subplots(n, 1, figsize=(11, 4.2 * n), squeeze=False)
    for ax, s in zip(axes[:, 0], per_seed, strict=True):
        for e in graph.edges.values():
            p = np.asarray(e.polyline)
            ax.plot(p[:, 0], p[:, 1], color="0.85", lw=7, solid_capstyle="round", zorder=0)
        for d in s["unseen"]:
            p = d["path"]
            if len(p):
                ax.plot(p[:, 0], p[:, 1], color=OUTCOME_COLOURS[d["outcome"]], lw=1.2)
                if d["outcome"] != "goal":
                    ax.plot(p[-1, 0], p[-1, 1], "x", color=OUTCOME_COLOURS[d["outcome"]], ms=7)
        tally = collections.Counter(d["outcome"] for d in s["unseen"])
        ax.set_title(
            f"seed {s['seed']}: unseen mine-map routes, "
            + ", ".join(f"{k} {v}" for k, v in sorted(tally.items()))
        )
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


RESULTS_HEAD = "## Beyond the paper: one policy for any route\n"


def refresh_results(docs: Path) -> bool:
    """Put :func:`results_section` in place of this study's section of ``docs/results.md``
    (``lhd experiment paper`` writes that file, with the section as this study last left it);
    False, nothing written, where there is no such file or section."""
    path = docs / "results.md"
    if not path.is_file():
        return False
    text = path.read_text()
    start = text.find(RESULTS_HEAD)
    if start < 0:
        return False
    end = text.find("\n## ", start + len(RESULTS_HEAD))
    end = len(text) if end < 0 else end + 1
    old = text[start:end]
    section = results_section(docs).rstrip("\n") + old[len(old.rstrip("\n")) :]
    atomic_write_text(path, text[:start] + section + text[end:])
    return True


def results_section(docs: Path) -> str:
    """What ``docs/results.md`` says of this study beside the definite-route results: each
    seed's unseen mine-map routes at the goal and the scripted agent's, from
    ``docs/any_route.json`` (written by ``lhd experiment routes``), or how to make it."""
    head = RESULTS_HEAD + "\n"
    path = docs / "any_route.json"
    if not path.is_file():
        return head + "Not run yet: `tools/run lhd experiment routes` writes `any_route.md`.\n"
    data = json.loads(path.read_text())
    scripted = data["scripted"]
    n = len(scripted)
    at_goal = sum(d["outcome"] == "goal" for d in scripted)
    rows = ["| seed | unseen mine-map routes at the goal | crashes | trained synthetic routes |"]
    rows.append("|---|---|---|---|")
    for s in data["seeds"]:
        u, k = s["unseen"], s["seen_synthetic"]
        goals = sum(d["outcome"] == "goal" for d in u)
        crashes = sum(d["outcome"] == "crash" for d in u)
        synth = sum(d["outcome"] == "goal" for d in k)
        rows.append(f"| {s['seed']} | {goals} of {len(u)} | {crashes} | {synth} of {len(k)} |")
    return (
        head
        + f"`{data['experiment']}.toml`, one TCB-DQN policy trained on routes of the synthetic "
        "scenes and of the real scans, driven greedily on the "
        f"{n} routes of `{data['eval_routes']}` it never trained on (one episode a route from "
        f"its start, radar noise on; the scripted agent with the same actions drives {at_goal} "
        "of them): "
        "[any_route.md](any_route.md), from `tools/run lhd experiment routes`.\n\n"
        + "\n".join(rows)
        + "\n"
    )

"""``lhd experiment routes``: one TCB-DQN policy for any route (``tcb_dqn_any_route.toml``),
several seeds in parallel, each driven greedily on routes of the mine map it never trained
on, written up in ``docs/any_route.md`` with a figure and ``any_route.json``.

Per seed: goals per 500 training episodes and in the last 100; the final greedy policy on the
unseen routes of the mine map (``lhd eval RUN --scenario configs/routes/jinchuan_mine_map
--unseen start_noise=0 start_yaw_noise=0``, one episode a route from its start, with the
config's radar noise; once more with the training's start noise), the same with the
hand-over as deployed (:data:`DEPLOYED`), on the held-out routes through 3 junctions
(:data:`HELD_OUT_ROUTES`) with and without it, and on the synthetic routes it trained on.
Beside them, what the TCB decisions can reach at all on the unseen and the held-out routes:
a scripted agent that decides as pure pursuit would (:func:`scripted_drive`). The drives run
on the experiment's processes (``jobs``), each independent of where it runs.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import time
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
from lhd_mujoco.studies.paper import (
    RunSpec,
    load_rows,
    map_jobs,
    refresh_section,
    seeds_provenance,
)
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
#: Routes through 3 junctions of the mine map (``lhd scenario routes ... --min-junctions 3
#: --max-junctions 3``): none of them trained on, none used to choose any setting.
HELD_OUT_ROUTES = "configs/routes/jinchuan_mine_map_3_junctions"
#: The hand-over as deployed beside the trained one: the wall-follower keeps control until the
#: route's next junction is within 12 m (``follower.route_within``). The policies train
#: without it; 12 m was chosen on the unseen routes of ``EVAL_ROUTES``, so only
#: ``HELD_OUT_ROUTES`` tests it cleanly.
DEPLOYED = ("follower.route_within=12",)
#: The greedy drives of a seed
DRIVES = (
    "unseen",
    "unseen_start_noise",
    "unseen_deployed",
    "held_out",
    "held_out_deployed",
    "seen_synthetic",
)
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


def _drive_jobs(root: Path) -> dict[str, list[tuple]]:
    """Per drive of :data:`DRIVES`, the greedy evaluations it is made of (arguments of
    :func:`_greedy`), in order."""
    mine, held = (str(paths.REPO_DIR / f) for f in (EVAL_ROUTES, HELD_OUT_ROUTES))
    return {
        "unseen": [(root, mine, True, EXACT_START)],
        "unseen_start_noise": [(root, mine, True)],
        "unseen_deployed": [(root, mine, True, EXACT_START + DEPLOYED)],
        "held_out": [(root, held, True, EXACT_START)],
        "held_out_deployed": [(root, held, True, EXACT_START + DEPLOYED)],
        "seen_synthetic": [
            (root, str(paths.REPO_DIR / s), False, EXACT_START) for s in TRAINED_SETS
        ],
    }


def _job(kind: str, args: tuple) -> list[dict[str, Any]]:
    """One of a report's drives, for :func:`~lhd_mujoco.studies.paper.map_jobs`: ``greedy``
    (:func:`_greedy`) or ``scripted`` (:func:`scripted_drive`)."""
    return _greedy(*args) if kind == "greedy" else scripted_drive(*args)


def seed_summary(root: Path, seed: int, drives: dict[str, list[dict]]) -> dict[str, Any]:
    """One seed's training figures and its greedy ``drives`` (see the module docstring)."""
    rows = load_rows(str(root))
    goal = rows["success"].astype(bool)
    n = len(goal)
    return {
        "seed": seed,
        "episodes": n,
        f"goals_per_{BLOCK}": [int(goal[k : k + BLOCK].sum()) for k in range(0, n, BLOCK)],
        "goals_last100": int(goal[-100:].sum()),
        "wall_s": float(rows["wall_time"].sum()) if n else 0.0,
        **drives,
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
    started: float,
    command: str,
    where: str,
    quick: bool,
    log: Callable[[str], None] = print,
    jobs: int = 1,
) -> Path:
    """``out/any_route.md``, ``out/any_route.json`` and ``out/figures/any_route.png`` from
    the finished runs ``results``, their greedy drives on ``jobs`` processes. ``started``:
    ``time.perf_counter()`` when the invocation began (the report states how long it took,
    its drives included)."""
    cfg = Run(Path(results[0]["root"])).experiment()  # the runs' config, as they trained

    def not_trained(folder: str) -> list:
        return [r for r in route_configs([str(paths.REPO_DIR / folder)]) if r not in cfg.env.routes]

    unseen_cfgs, held_cfgs = not_trained(EVAL_ROUTES), not_trained(HELD_OUT_ROUTES)
    # every drive of the report, each an evaluation of one run or the scripted agent on one
    # route set, on `jobs` processes
    jobs_of = [
        (i, name, ("greedy", args))
        for i, r in enumerate(results)
        for name, calls in _drive_jobs(Path(r["root"])).items()
        for args in calls
    ]
    for name, routes in (("unseen", unseen_cfgs), ("held_out", held_cfgs)):
        env = dataclasses.replace(cfg.env, routes=tuple(routes))
        jobs_of.append((-1, name, ("scripted", (dataclasses.replace(cfg, env=env),))))
    log(
        f"  {len(jobs_of)} drives ({len(unseen_cfgs)} unseen routes, {len(held_cfgs)} held out, "
        f"the scripted agent on both) on {jobs} process(es)"
    )
    finished = 0

    def progress(k: int, drive: list[dict]) -> None:
        nonlocal finished
        finished += 1
        i, name, _ = jobs_of[k]
        who = "scripted agent" if i < 0 else f"seed {results[i]['spec'].seed}"
        goals = sum(d["outcome"] == "goal" for d in drive)
        log(f"  [{finished}/{len(jobs_of)}] {who}, {name}: {goals} of {len(drive)} at the goal")

    outs = map_jobs(_job, [job for *_, job in jobs_of], jobs, on_done=progress)
    drives: list[dict[str, list]] = [{name: [] for name in DRIVES} for _ in results]
    scripted_of: dict[str, list[dict]] = {}
    for (i, name, _), done in zip(jobs_of, outs, strict=True):
        if i < 0:
            scripted_of[name] = done
            for d in done:
                if d["outcome"] != "goal":
                    log(f"  scripted: {d['route']}: {d['outcome']} at ({d['xy'][0]}, {d['xy'][1]})")
        else:
            drives[i][name] += done
    per_seed = [
        seed_summary(Path(r["root"]), r["spec"].seed, d)
        for r, d in zip(results, drives, strict=True)
    ]
    scripted, scripted_held = scripted_of["unseen"], scripted_of["held_out"]
    scripted_by = {s["route"]: s["outcome"] for s in scripted + scripted_held}
    n_unseen, n_held = len(unseen_cfgs), len(held_cfgs)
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
            time.perf_counter() - started,
            reused=sum(bool(r.get("cached")) for r in results),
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
    deployed = " ".join(DEPLOYED)
    md.append(
        f"Beside them, the hand-over as it may be deployed, `{deployed}` (the wall-follower "
        "keeps control until the route's next junction is within that distance; the policies "
        "trained without it), judged on the same unseen routes, where its distance was chosen, "
        f"so not a clean test; and the held-out test: the {n_held} routes through 3 junctions "
        f"of `{HELD_OUT_ROUTES}`, which nothing was trained on or chosen with (`lhd eval RUN "
        f"--scenario {HELD_OUT_ROUTES} --unseen {' '.join(EXACT_START)} [{deployed}]`), "
        f"where the scripted agent drives {count(scripted_held)} of the {n_held}.\n"
    )
    if cfg.demo_episodes:
        md.append(demonstrations_line(cfg))

    def share(drives: list[dict]) -> str:
        return (
            f"{count(drives)} of {len(drives)} ({100 * count(drives) / max(1, len(drives)):.0f} %)"
        )

    head = f"| seed | goals per {BLOCK} training episodes | goals in the last 100 | unseen "
    head += "mine-map routes at the goal | crashes | the same with start noise | the same, "
    head += f"`{deployed}` | held-out 3-junction routes at the goal | the same, `{deployed}` "
    head += "| trained synthetic routes at the goal |"
    md += [head, "|---" * 10 + "|"]
    for s in per_seed:
        u, k, v = s["unseen"], s["seen_synthetic"], s["unseen_start_noise"]
        cells = [
            str(s["seed"]),
            " ".join(str(v) for v in s[f"goals_per_{BLOCK}"]),
            str(s["goals_last100"]),
            share(u),
            str(count(u, "crash")),
            f"{count(v)} of {len(v)}",
            share(s["unseen_deployed"]),
            share(s["held_out"]),
            share(s["held_out_deployed"]),
            f"{count(k)} of {len(k)}",
        ]
        md.append("| " + " | ".join(cells) + " |")
    md.append("")
    letter = {"goal": "G", "crash": "C", "time out": "T"}
    for title, routes, names in (
        ("Per unseen route", unseen_cfgs, ("unseen", "unseen_deployed")),
        ("Per held-out route", held_cfgs, ("held_out", "held_out_deployed")),
    ):
        md.append(f"{title} (G goal, C crash, T time out; the distance driven along it):\n")
        seeds = [f"seed {s['seed']}{extra}" for s in per_seed for extra in ("", f", {deployed}")]
        md += ["| route | scripted | " + " | ".join(seeds) + " |"]
        md.append("|---" * (2 + len(seeds)) + "|")
        by_route = [{d["route"]: d for d in s[n]} for s in per_seed for n in names]
        for c in routes:
            cells = [c.description, letter[scripted_by[c.description]]]
            for of in by_route:
                d = of[c.description]
                cells.append(f"{letter[d['outcome']]} ({d['progress_m']:.0f} m)")
            md.append("| " + " | ".join(cells) + " |")
        md.append("")
    md.append("![unseen routes driven](figures/any_route.png)\n")
    _figure(per_seed, out / "figures" / "any_route.png")
    data = {
        "experiment": EXPERIMENT,
        "eval_routes": EVAL_ROUTES,
        "held_out_routes": HELD_OUT_ROUTES,
        "deployed": list(DEPLOYED),
        "scripted": scripted,
        "scripted_held_out": scripted_held,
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
    for name in ("unseen", "unseen_deployed", "held_out", "held_out_deployed"):
        rates = ", ".join(f"{count(s[name])}/{len(s[name])}" for s in per_seed)
        log(f"  {name} routes at the goal per seed: {rates}")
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
    return refresh_section(docs / "results.md", RESULTS_HEAD, results_section(docs))


def results_section(docs: Path) -> str:
    """What ``docs/results.md`` says of this study beside the definite-route results: each
    seed's unseen mine-map routes at the goal (and with the hand-over deployed, and the
    held-out routes with it) and the scripted agent's, from
    ``docs/any_route.json`` (written by ``lhd experiment routes``), or how to make it."""
    head = RESULTS_HEAD + "\n"
    path = docs / "any_route.json"
    if not path.is_file():
        return head + "Not run yet: `tools/run lhd experiment routes` writes `any_route.md`.\n"
    data = json.loads(path.read_text())
    scripted, held = data["scripted"], data["scripted_held_out"]
    deployed = " ".join(data["deployed"])

    def goals(drives: list[dict], outcome: str = "goal") -> int:
        return sum(d["outcome"] == outcome for d in drives)

    rows = [
        "| seed | unseen mine-map routes at the goal | crashes | the same, "
        f"`{deployed}` | held-out 3-junction routes, `{deployed}` | trained synthetic routes |"
    ]
    rows.append("|---|---|---|---|---|---|")
    for s in data["seeds"]:
        u, k = s["unseen"], s["seen_synthetic"]
        dep, out = s["unseen_deployed"], s["held_out_deployed"]
        rows.append(
            f"| {s['seed']} | {goals(u)} of {len(u)} | {goals(u, 'crash')} | "
            f"{goals(dep)} of {len(dep)} | {goals(out)} of {len(out)} | {goals(k)} of {len(k)} |"
        )
    return (
        head
        + f"`{data['experiment']}.toml`, one TCB-DQN policy trained on routes of the synthetic "
        "scenes and of the real scans, driven greedily on the "
        f"{len(scripted)} routes of `{data['eval_routes']}` it never trained on (one episode a "
        "route from its start, radar noise on; the scripted agent with the same actions drives "
        f"{goals(scripted)} of them), and with the hand-over deployed as `{deployed}` on those "
        f"and on the {len(held)} routes through 3 junctions of `{data['held_out_routes']}`, "
        "held out from training and from the choice of that setting (the scripted agent "
        f"drives {goals(held)}): "
        "[any_route.md](any_route.md), from `tools/run lhd experiment routes`.\n\n"
        + "\n".join(rows)
        + "\n"
    )

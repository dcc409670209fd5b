"""``lhd eval RUN``: the greedy policy of a finished run for N episodes, reported like the
paper's Tables 5-7 (each episode's action sequence and score) with success and crash rates, time
to goal, path length and articulation reversals."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lhd_mujoco.config import EnvCfg, apply_overrides, from_dict, to_dict
from lhd_mujoco.envs.make import action_names, for_episode, inner, make_env
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.envs.scenario import route_configs, scenario_config
from lhd_mujoco.learning.train import load_policy
from lhd_mujoco.machine.presets import machine as preset
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import recording
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.util.atomic import atomic_write_json, atomic_write_text

#: Arrows as the paper's tables draw the actions (decrease = turn right in this model).
ARROWS = {
    "forward": "↑",
    "backward": "↓",
    "left": "←",
    "right": "→",
    "increase": "←",
    "decrease": "→",
    "hold": "·",
}
EVAL_SEED = 1_000_000


def actions_table(
    rows: list[tuple[str, list[str], list[str]]], tail: tuple[str, ...] = ("score",)
) -> str:
    """A Markdown table of episodes' actions as the paper's Tables 5-7 draw them: one row of
    (label, action names, trailing cells) per episode, "/" after an episode's last step."""
    width = max((len(acts) for _, acts, _ in rows), default=0)
    cols = ["episode", *(f"step {i + 1}" for i in range(width)), *tail]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for label, acts, cells in rows:
        steps = [ARROWS.get(a, a) for a in acts] + ["/"] * (width - len(acts))
        lines.append("| " + " | ".join([label, *steps, *cells]) + " |")
    return "\n".join(lines)


def articulation_reversals(articulations: list[float], tolerance: float = math.radians(1.0)) -> int:
    """How often the steering changes direction (left to right or back) over an episode."""
    reversals, direction, last = 0, 0, None
    for g in articulations:
        if last is not None and abs(g - last) > tolerance:
            d = 1 if g > last else -1
            if direction and d != direction:
                reversals += 1
            direction = d
        if last is None or abs(g - last) > tolerance:
            last = g
    return reversals


def path_length(log: EpisodeLog) -> float:
    pts = log.path()
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


@dataclasses.dataclass
class EvalReport:
    run: str
    episodes: list[dict[str, Any]]
    folder: Path | None = None
    """Where the evaluation was written (``eval.json``, ``eval.md``, ``episodes/``)."""

    @property
    def summary(self) -> dict[str, float]:
        eps = self.episodes
        goals = [e["time_to_goal"] for e in eps if e["success"]]
        return {
            "episodes": len(eps),
            "success_rate": float(np.mean([e["success"] for e in eps])),
            "crash_rate": float(np.mean([e["crash"] for e in eps])),
            "mean_return": float(np.mean([e["return"] for e in eps])),
            "mean_time_to_goal": float(np.mean(goals)) if goals else math.nan,
            "mean_path_length": float(np.mean([e["path_length"] for e in eps])),
            "mean_reversals": float(np.mean([e["reversals"] for e in eps])),
            "routes": len(self.by_route()),
            "routes_at_goal": sum(all(ok) for ok in self.by_route().values()),
        }

    def by_route(self) -> dict[str, list[bool]]:
        """Each route's episodes' success, in the order first driven."""
        out: dict[str, list[bool]] = {}
        for e in self.episodes:
            out.setdefault(e.get("route", ""), []).append(bool(e["success"]))
        return out

    def table(self) -> str:
        """A Markdown table like the paper's Tables 5-7 (with each episode's route when the
        episodes drove several)."""
        several = len(self.by_route()) > 1
        return actions_table(
            [
                (
                    f"{e['episode']} ({e['route']})" if several else str(e["episode"]),
                    e["actions"],
                    [
                        f"{e['agent_return']:.2f}",
                        "goal" if e["success"] else "crash" if e["crash"] else "time out",
                    ],
                )
                for e in self.episodes
            ],
            tail=("score", "outcome"),
        )

    def lines(self) -> list[str]:
        s = self.summary
        return [
            f"{self.run}: {s['episodes']} greedy episodes",
            f"  success rate       {100 * s['success_rate']:.0f} %",
            f"  crash rate         {100 * s['crash_rate']:.0f} %",
            f"  mean return        {s['mean_return']:.2f}",
            f"  time to goal       {s['mean_time_to_goal']:.1f} s (successful episodes)",
            f"  path length        {s['mean_path_length']:.1f} m",
            f"  steering reversals {s['mean_reversals']:.1f} per episode",
        ] + (
            [f"  routes at the goal {s['routes_at_goal']} of {s['routes']} (every episode)"]
            if s["routes"] > 1
            else []
        )


@torch.no_grad()
def mean_q(nets: list[torch.nn.Module], obs: np.ndarray) -> np.ndarray:
    """The mean of ``nets``' Q-values of ``obs`` (one network: its own, to the bit)."""
    x = torch.as_tensor(obs, dtype=torch.float32)[None]
    return torch.stack([net(x)[0] for net in nets]).mean(dim=0).numpy()


def _run_policy(run: Run) -> tuple[torch.nn.Module, dict[str, Any]]:
    """The finished run's Q-network and its metadata (``load_policy``)."""
    if not run.policy.is_file():
        raise FileNotFoundError(f"{run.root}: the run has no policy.pt yet (is it finished?)")
    return load_policy(run.policy)


def _member(root: Path, meta: dict[str, Any]) -> torch.nn.Module:
    """The Q-network of the finished run ``root``, checked to take the states and give the
    actions of the policy whose ``meta`` is given."""
    run = Run(root)
    q, other = _run_policy(run)
    for key in ("observation_names", "n_actions"):
        if other[key] != meta[key]:
            raise ValueError(
                f"{run.policy}: {key} {other[key]} differ from the evaluated run's {meta[key]}"
            )
    return q


def evaluate(
    root: Path,
    episodes: int | None = None,
    record: bool = True,
    progress: bool = True,
    scenario: str | None = None,
    machine: str | None = None,
    unseen: bool = False,
    env_overrides: tuple[str, ...] = (),
    with_runs: tuple[Path, ...] = (),
) -> EvalReport:
    """Run the greedy policy of the run in ``root``; writes ``eval/`` there (``eval_<scenario>/``
    when ``scenario``, a bundled name, a TOML file or a folder of them (a route set:
    ``episodes`` per route, every route in turn), replaces what it trained on;
    ``..._<machine>`` when ``machine``, a preset name, replaces the machine it trained with).
    ``episodes``: default 10 (1 per route of a folder). ``unseen``: of a folder, only the
    routes the run did not train on (``eval_<folder>_unseen/``). ``env_overrides``:
    ``key=value`` settings of the environment to evaluate under instead of the run's (its
    ``env.`` keys without the prefix, e.g. ``start_noise=0``; the folder's name gets them).
    ``with_runs``: other finished runs of the same states and actions (other seeds, say)
    whose Q-networks decide together with this one's: the greedy action of their mean
    Q-values, one policy (``..._with_<their folders>``)."""
    from tqdm import tqdm

    run = Run(root)
    cfg = run.experiment()
    q, meta = _run_policy(run)
    nets = [q, *(_member(Path(other), meta) for other in with_runs)]
    env_cfg = cfg.env
    if env_overrides:
        tree = apply_overrides(to_dict(env_cfg), list(env_overrides))
        env_cfg = from_dict(EnvCfg, tree, where=f"{run.root}: evaluation overrides")
    out = run.root / "eval"
    if unseen and (scenario is None or not Path(scenario).is_dir()):
        raise ValueError("unseen routes: give a folder of routes as the scenario")
    if scenario is not None and Path(scenario).is_dir():
        routes = tuple(route_configs([scenario]))
        out = run.root / f"eval_{Path(scenario).resolve().name}"
        if unseen:
            routes = tuple(r for r in routes if r not in cfg.env.routes)
            if not routes:
                raise ValueError(f"{scenario}: the run {run.root} trained on every route here")
            out = out.with_name(f"{out.name}_unseen")
        env_cfg = dataclasses.replace(env_cfg, routes=routes, route_draw="cycle")
        episodes = (episodes or 1) * len(routes)
    elif scenario is not None:
        env_cfg = dataclasses.replace(env_cfg, scenario=scenario_config(scenario), routes=())
        out = run.root / f"eval_{Path(scenario).stem}"
    episodes = episodes or 10
    if machine is not None:
        env_cfg = dataclasses.replace(env_cfg, lhd=preset(machine))
        out = out.with_name(f"{out.name}_{machine}")
    if env_overrides:
        out = out.with_name("_".join([out.name, *(o.replace(" ", "") for o in env_overrides)]))
    if with_runs:
        out = out.with_name("_".join([out.name, "with", *(Path(o).name for o in with_runs)]))
    env = make_env(env_cfg, cfg.algorithm)
    lhd = inner(env)
    names = action_names(env)
    if meta["observation_names"] != lhd.observation_names():
        raise ValueError(
            f"{run.policy}: trained on {meta['observation_names']}, "
            f"the environment gives {lhd.observation_names()}"
        )

    def greedy(obs: np.ndarray) -> tuple[int, np.ndarray]:
        qv = mean_q(nets, obs)
        return int(np.argmax(qv)), qv

    rows = []
    target = out / "eval.rrd" if record else None
    # closed at the end: the environments' tiles go now, not when a garbage collection finds
    # their reference cycles (a process running drive after drive grew to 9.8 GB without)
    with contextlib.closing(env), recording(target, f"{cfg.name}-eval") as rec:
        for i in tqdm(range(episodes), disable=not progress, desc="eval", unit="ep"):
            seed = EVAL_SEED + i
            lhd = for_episode(env, seed)
            on_step = None
            if rec is not None:
                rec.log_world(lhd)
                rec.begin_episode(i)

                def on_step(e, record, qv, ep=i) -> None:
                    rec.log_step(e, record, ep, qv, names)

            ep = rollout(env, greedy, seed, on_step=on_step)
            log = EpisodeLog.from_episode(
                ep, to_dict(lhd.cfg), i, success=ep.success, crashed=ep.crashed
            )
            if rec is not None:
                rec.end_episode(i, ep.episode_return)
            steps = log.steps
            rows.append(
                {
                    "episode": i,
                    "seed": seed,
                    "route": lhd.scenario.cfg.description,
                    "return": ep.episode_return,
                    "agent_return": ep.agent_return,
                    "success": ep.success,
                    "crash": ep.crashed,
                    "time_to_goal": ep.sim_time if ep.success else math.nan,
                    "path_length": path_length(log),
                    "reversals": articulation_reversals([s.articulation for s in steps]),
                    "actions": [names[s.action] for s in steps if s.driver == "agent"],
                    "agent_steps": ep.agent_steps,
                    "follower_steps": ep.follower_steps,
                    "progress": ep.progress,
                }
            )
            log.save(out / "episodes" / f"episode_{i:05d}.json")
    report = EvalReport(cfg.name, rows, out)
    atomic_write_json(out / "eval.json", {"summary": report.summary, "episodes": rows}, indent=2)
    atomic_write_text(out / "eval.md", "\n".join(report.lines()) + "\n\n" + report.table() + "\n")
    return report

"""``lhd experiment network``: TCB-DQN told its route (``tcb_dqn_network_dispatch.toml``) on the
two-intersection network, several seeds of the paper's 2,000 episodes each, in parallel, written
up in ``docs/network_dispatch.md`` with a figure and ``network_dispatch.json``.

Per seed: the first episode passing each intersection (the front axle 5 m beyond it along the
route), passes and goals per 200 episodes, goals in the last 50, and the final greedy policy's
episode (the start has no noise: one episode is all of them). Across seeds: how many reach the
goal within the budget, and the first goal's episode with a 95 % t interval.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco.envs.scenario import resolve_scenario
from lhd_mujoco.learning.evaluate import evaluate
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.studies.paper import (
    RunSpec,
    ci95,
    converged_at,
    load_rows,
    map_jobs,
    seeds_provenance,
)

EXPERIMENT = "tcb_dqn_network_dispatch"
#: An intersection counts as passed when the front axle gets this far beyond it [m].
BEYOND = 5.0
BLOCK = 200  # episodes per column of the per-block counts


def plan_runs(seeds: int, episodes: int) -> list[RunSpec]:
    return [
        RunSpec("network", "dispatch", EXPERIMENT, (f"episodes={episodes}",), seed)
        for seed in range(seeds)
    ]


def junctions_along_route(experiment: str = EXPERIMENT) -> list[float]:
    """Where the route of ``experiment``'s scenario passes its junctions [m along it]."""
    return resolve_scenario(load_experiment(experiment).env.scenario).junctions_along_route()


def summary(
    rows: dict[str, np.ndarray], junctions: list[float], block: int = BLOCK
) -> dict[str, Any]:
    """The training figures of one run (``load_rows``) on a route with ``junctions``, counts
    per ``block`` episodes."""
    prog, goal = rows["progress"], rows["success"].astype(bool)
    n = len(goal)

    def first(flags: np.ndarray) -> int | None:
        hits = np.flatnonzero(flags)
        return int(hits[0]) if len(hits) else None

    def per_block(flags: np.ndarray) -> list[int]:
        return [int(flags[k : k + block].sum()) for k in range(0, n, block)]

    out: dict[str, Any] = {"episodes": n}
    for i, s in enumerate(junctions, 1):
        passed = prog > s + BEYOND
        out[f"j{i}_first"] = first(passed)
        out[f"j{i}_passes_per_{block}"] = per_block(passed)
    out["goal_first"] = first(goal)
    out["goals"] = int(goal.sum())
    out[f"goals_per_{block}"] = per_block(goal)
    out["goals_last50"] = int(goal[-50:].sum())
    # the paper's rows' criterion: 16 of 20 at the goal; and so to the end of training
    out["converged"] = converged_at(goal)
    out["stable_from"] = converged_at(goal, to_the_end=True)
    out["furthest_m"] = float(prog.max()) if n else None
    out["wall_s"] = float(rows["wall_time"].sum()) if n else 0.0
    return out


def greedy(root: str | Path) -> dict[str, Any]:
    """The final greedy policy's episode (``lhd eval RUN --episodes 1``, no recording)."""
    report = evaluate(Path(root), episodes=1, record=False, progress=False)
    ep = report.episodes[0]
    return {"goal": bool(ep["success"]), "crash": bool(ep["crash"]), "return": ep["agent_return"]}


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
    """``out/network_dispatch.md``, ``out/network_dispatch.json`` and
    ``out/figures/network_dispatch.png`` from the finished runs ``results``, their greedy
    episodes on ``jobs`` processes. ``started``: ``time.perf_counter()`` when the
    invocation began (the report states how long it took, its drives included)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    junctions = junctions_along_route()
    per_seed = []
    greedies = map_jobs(greedy, [(r["root"],) for r in results], jobs)
    for r, g in zip(results, greedies, strict=True):
        rows = load_rows(r["root"])
        s = {"seed": r["spec"].seed, **summary(rows, junctions), **{"greedy": g}}
        s["goal_curve"] = rows["success"].astype(float).tolist()
        per_seed.append(s)
    episodes = max(s["episodes"] for s in per_seed)
    reached = [s for s in per_seed if s["goal_first"] is not None]
    firsts = [float(s["goal_first"]) for s in reached]
    md = ["# TCB-DQN told its route: the two-intersection network\n"]
    md.append(
        seeds_provenance(
            command,
            quick,
            len(per_seed),
            EXPERIMENT,
            f"{episodes} episodes each",
            where,
            sum(s["wall_s"] for s in per_seed),
            time.perf_counter() - started,
            reused=sum(bool(r.get("cached")) for r in results),
        )
    )
    md.append(
        "The route passes its junctions at "
        + " and ".join(f"{s:.1f} m" for s in junctions)
        + f"; an intersection counts as passed when the front axle gets {BEYOND:.0f} m beyond "
        "it. Greedy: the final policy's episode (`lhd eval RUN --episodes 1`; the start has no "
        "noise, so every greedy episode is this one).\n"
    )
    head = "| seed | 1st intersection first passed | 2nd first passed | goal first reached "
    head += f"| goals per {BLOCK} episodes | goals in the last 50 | converged (16 of 20) "
    head += "| stable to the end from | greedy | training |"
    md += [head, "|---" * 10 + "|"]
    for s in per_seed:
        g = s["greedy"]
        outcome = "goal" if g["goal"] else "crash" if g["crash"] else "time out"
        cells = [
            str(s["seed"]),
            episode_text(s["j1_first"]),
            episode_text(s["j2_first"]),
            episode_text(s["goal_first"]),
            " ".join(str(v) for v in s[f"goals_per_{BLOCK}"]),
            str(s["goals_last50"]),
            episode_text(s["converged"]),
            episode_text(s["stable_from"]),
            f"{outcome} ({g['return']:.0f})",
            f"{s['wall_s'] / 60:.0f} min",
        ]
        md.append("| " + " | ".join(cells) + " |")
    md.append("")
    line = f"{len(reached)} of {len(per_seed)} seeds reach the goal within {episodes} episodes"
    if len(firsts) >= 2:
        mean, half = ci95(firsts)
        line += f"; the first goal at episode {mean:.0f} ± {half:.0f} (95 % t interval)"
    greedy_goals = sum(s["greedy"]["goal"] for s in per_seed)
    line += f"; {greedy_goals} of {len(per_seed)} final greedy policies drive it"
    conv = sum(s["converged"] is not None for s in per_seed)
    stable = sum(s["stable_from"] is not None for s in per_seed)
    line += f"; {conv} converge (16 of 20 episodes at the goal), {stable} "
    line += "holds it to the end" if stable == 1 else "hold it to the end"
    md.append(line + ".\n")
    md.append("![goals per 100 episodes](figures/network_dispatch.png)\n")
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for s in per_seed:
        curve = np.asarray(s["goal_curve"])
        k = max(1, min(100, len(curve)))
        rate = np.convolve(curve, np.ones(k) / k, mode="valid")
        ax.plot(np.arange(len(rate)) + k, 100 * rate, label=f"seed {s['seed']}")
    ax.set_xlabel("episode")
    ax.set_ylabel("episodes at the goal [%, last 100]")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{EXPERIMENT}: the two-intersection network")
    fig.tight_layout()
    fig.savefig(figs / "network_dispatch.png", dpi=110)
    plt.close(fig)
    data = {
        "experiment": EXPERIMENT,
        "junctions_m": junctions,
        "passed_when": f"front axle {BEYOND} m beyond it along the route",
        "seeds": [{k: v for k, v in s.items() if k != "goal_curve"} for s in per_seed],
    }
    (out / "network_dispatch.json").write_text(json.dumps(data, indent=1) + "\n")
    path = out / "network_dispatch.md"
    tmp = out / ".network_dispatch.md.tmp"
    tmp.write_text("\n".join(md) + "\n")
    os.replace(tmp, path)
    log(f"  {line}")
    return path


def episode_text(e: int | None) -> str:
    """An episode number for a report's table; ``never`` where there is none."""
    return "never" if e is None or (isinstance(e, float) and math.isnan(e)) else str(e)

"""``lhd experiment learner``: the far-sighted learner preset (``configs/learners/multistep.toml``:
the stable preset with 5-step returns, a discount of 0.99 and self-imitation) on the
intersection, pure DQN (Eq. 8, the paper's states and actions) and TCB-DQN (Eq. 9), several seeds
each, in parallel, written up in ``docs/learner.md`` with a figure and ``learner.json``, and as a
section of ``docs/results.md`` beside the paper's turning rows.

Per run: the first goal, goals per block of episodes, the paper's convergence criterion (16 of
20 episodes at the goal) and its stricter reading (so to the end of training), the success rate
of the last 20 episodes, and the final greedy policy's evaluation episodes. Across seeds: 95 % t
intervals.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco.learning.evaluate import evaluate
from lhd_mujoco.studies import network
from lhd_mujoco.studies.network import episode_text
from lhd_mujoco.studies.paper import (
    RunSpec,
    fmt_ci,
    load_rows,
    map_jobs,
    refresh_section,
    seeds_provenance,
)
from lhd_mujoco.util.atomic import atomic_write_json, atomic_write_text

PRESET = "multistep"
#: label: (experiment, what it is, the paper's turning row it stands beside)
ROWS = {
    "dqn": ("dqn_intersection", "pure DQN (Eq. 8)", "about 450 episodes"),
    "tcb": ("tcb_dqn_intersection", "TCB-DQN (Eq. 9)", "about 100 episodes"),
}
#: TCB-DQN's budget: the paper study's turning budget (pure DQN gets the study's episodes).
TCB_EPISODES = 300
BLOCK = 250  # episodes per column of the per-block counts
GREEDY_EPISODES = 10
RESULTS_HEAD = "## Beside the paper: a learner that finds the turn (`dqn=multistep`)\n"


def plan_runs(seeds: int, episodes: int) -> list[RunSpec]:
    """Pure DQN for ``episodes`` and TCB-DQN for at most :data:`TCB_EPISODES`, ``seeds`` each."""
    budget = {"dqn": episodes, "tcb": min(episodes, TCB_EPISODES)}
    return [
        RunSpec("learner", label, ROWS[label][0], (f"dqn={PRESET}", f"episodes={budget[label]}"), s)
        for s in range(seeds)
        for label in ROWS
    ]


def summary(rows: dict[str, np.ndarray]) -> dict[str, Any]:
    """The training figures of one run (``load_rows``): those of :func:`network.summary` (no
    junctions to pass), per :data:`BLOCK` episodes, and the success rate of the last 20."""
    goal = rows["success"]
    return {
        **network.summary(rows, [], BLOCK),
        "final_success": float(goal[-20:].mean()) if len(goal) else 0.0,
    }


def greedy(root: str | Path, episodes: int) -> dict[str, Any]:
    """The final greedy policy's evaluation (``lhd eval RUN --episodes N``, no recording)."""
    report = evaluate(Path(root), episodes=episodes, record=False, progress=False)
    return {
        "episodes": len(report.episodes),
        "goals": sum(bool(e["success"]) for e in report.episodes),
        "crashes": sum(bool(e["crash"]) for e in report.episodes),
    }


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
    """``out/learner.md``, ``out/learner.json``, ``out/figures/learner.png`` and this study's
    section of ``out/results.md`` (where that file is) from the finished runs ``results``, their
    greedy evaluations on ``jobs`` processes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_greedy = 1 if quick else GREEDY_EPISODES
    greedies = map_jobs(greedy, [(r["root"], n_greedy) for r in results], jobs)
    runs = []
    for r, g in zip(results, greedies, strict=True):
        rows = load_rows(r["root"])
        curve = rows["success"].astype(float).tolist()
        spec = r["spec"]
        runs.append({"label": spec.label, "seed": spec.seed, **summary(rows), "greedy": g,
                     "goal_curve": curve})  # fmt: skip
    runs.sort(key=lambda r: (list(ROWS).index(r["label"]), r["seed"]))
    seeds = len({r["seed"] for r in runs})
    md = ["# The far-sighted learner preset on the intersection\n"]
    md.append(
        seeds_provenance(
            command,
            quick,
            seeds,
            "dqn_intersection",
            f"pure DQN for {_budget(runs, 'dqn')} episodes; the same seeds of "
            f"`tcb_dqn_intersection.toml` for {_budget(runs, 'tcb')}, both with `dqn={PRESET}`",
            where,
            sum(r["wall_s"] for r in runs),
            time.perf_counter() - started,
            reused=sum(bool(r.get("cached")) for r in results),
        )
    )
    md.append(
        f"`configs/learners/{PRESET}.toml`: the stable preset (Double DQN, Huber loss, 64 "
        "neurons, memory 20,000, batch 64, learning rate 0.001, target every 200 learning "
        "steps) with 5-step returns (`dqn.n_step`), a discount of 0.99 and self-imitation "
        "(`dqn.self_imitation`: the training episodes that reach the goal are kept and taught "
        "with DQfD's margin, a quarter of each batch). Exploration over the default 1,500 "
        "decisions. Greedy: the final policy's "
        f"{n_greedy} evaluation episode{'s' if n_greedy != 1 else ''} (`lhd eval RUN`).\n"
    )
    head = "| run | seed | first goal | goals per "
    head += f"{BLOCK} episodes | converged (16 of 20) | stable to the end from "
    head += "| final success (last 20) | greedy at the goal | training |"
    md += [head, "|---" * 9 + "|"]
    for r in runs:
        g = r["greedy"]
        cells = [
            ROWS[r["label"]][1],
            str(r["seed"]),
            episode_text(r["goal_first"]),
            " ".join(str(v) for v in r[f"goals_per_{BLOCK}"]),
            episode_text(r["converged"]),
            episode_text(r["stable_from"]),
            f"{r['final_success']:.2f}",
            f"{g['goals']} of {g['episodes']}",
            f"{r['wall_s'] / 60:.1f} min",
        ]
        md.append("| " + " | ".join(cells) + " |")
    md.append("")
    md += summary_lines(runs)
    md.append("![episodes at the goal](figures/learner.png)\n")
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(ROWS), figsize=(11, 3.6), sharey=True)
    for ax, label in zip(np.atleast_1d(axes), ROWS, strict=True):
        for r in (r for r in runs if r["label"] == label):
            curve = np.asarray(r["goal_curve"])
            k = max(1, min(50, len(curve)))
            rate = np.convolve(curve, np.ones(k) / k, mode="valid")
            ax.plot(np.arange(len(rate)) + k, 100 * rate, label=f"seed {r['seed']}")
        ax.set_title(f"{ROWS[label][1]}, dqn={PRESET}")
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    np.atleast_1d(axes)[0].set_ylabel("episodes at the goal [%, last 50]")
    np.atleast_1d(axes)[0].set_ylim(0, 100)
    fig.tight_layout()
    fig.savefig(figs / "learner.png", dpi=110)
    plt.close(fig)
    data = {"preset": PRESET, "runs": [{k: v for k, v in r.items() if k != "goal_curve"}
                                       for r in runs]}  # fmt: skip
    atomic_write_json(out / "learner.json", data, indent=1)
    path = atomic_write_text(out / "learner.md", "\n".join(md) + "\n")
    if refresh_section(out / "results.md", RESULTS_HEAD, results_section(out)):
        log(f"  {out / 'results.md'}: its section of this study refreshed")
    for line in summary_lines(runs):
        log(f"  {line}")
    return path


def summary_lines(runs: list[dict[str, Any]]) -> list[str]:
    """One line per row of :data:`ROWS`: how many seeds reach the goal, converge and stay
    converged, with 95 % t intervals, and how many greedy policies drive to the goal."""
    out = []
    for label, (_, what, paper) in ROWS.items():
        mine = [r for r in runs if r["label"] == label]
        if not mine:
            continue
        n = len(mine)
        conv = [float(r["converged"]) for r in mine if r["converged"] is not None]
        stable = [float(r["stable_from"]) for r in mine if r["stable_from"] is not None]
        first = [float(r["goal_first"]) for r in mine if r["goal_first"] is not None]
        greedy_ok = sum(r["greedy"]["goals"] == r["greedy"]["episodes"] for r in mine)
        out.append(
            f"{what}, `dqn={PRESET}`, {_budget(mine, label)} episodes: {len(first)} of {n} "
            f"seeds reach the goal{_at(first, 'first at episode')}, {len(conv)} of {n} converge"
            f" ({_at(conv, 'at episode', '; ')}the paper: {paper}), {len(stable)} of {n} stay "
            f"converged to the end{_at(stable, 'from episode')}; final success "
            f"{fmt_ci([r['final_success'] for r in mine], 2)}; {greedy_ok} of {n} final greedy "
            "policies reach the goal in every evaluation episode.\n"
        )
    return out


def results_section(docs: Path) -> str:
    """What ``docs/results.md`` says of this study, from ``docs/learner.json`` (written by
    ``lhd experiment learner``), or how to make it."""
    head = RESULTS_HEAD + "\n"
    path = docs / "learner.json"
    if not path.is_file():
        return head + "Not run yet: `tools/run lhd experiment learner` writes `learner.md`.\n"
    runs = json.loads(path.read_text())["runs"]
    intro = (
        f"Beside the paper's Table 3 and the stable preset above, `configs/learners/{PRESET}.toml`"
        " adds 5-step returns, a discount of 0.99 and self-imitation; generated by "
        "`tools/run lhd experiment learner` (per seed: [learner.md](learner.md)).\n\n"
    )
    return head + intro + "\n".join(summary_lines(runs))


def _budget(runs: list[dict[str, Any]], label: str) -> int:
    return max((r["episodes"] for r in runs if r["label"] == label), default=0)


def _at(values: list[float], what: str, then: str = "") -> str:
    """``what mean ± half-width`` of ``values`` across seeds, in brackets (or followed by
    ``then``); nothing where there are none."""
    if not values:
        return ""
    at = f"{what} {fmt_ci(values, 0)}"
    return at + then if then else f" ({at})"

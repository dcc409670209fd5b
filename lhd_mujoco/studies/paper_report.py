"""The write-up of ``lhd experiment paper``: figures and ``results.md`` beside the paper's
numbers (analysis helpers are in :mod:`lhd_mujoco.studies.paper`)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.envs.rollout import follower_policy, rollout
from lhd_mujoco.envs.tasks import TASKS
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.learning.evaluate import actions_table
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.studies import any_route, learner
from lhd_mujoco.studies.paper import (
    PAPER,
    Plan,
    ci95,
    converged_at,
    first_episode,
    fmt_ci,
    load_rows,
    versions,
)
from lhd_mujoco.viz.plots import stages_of, trajectories_png

CONVERGENCE = (
    "the first episode from which the success rate over the next 20 episodes is at least 80 % "
    '("stable to the end" adds that it stays so to the end of training)'
)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    _plt().close(fig)
    os.replace(tmp, path)
    return f"figures/{path.name}"


def _by(results: list[dict[str, Any]], study: str, label: str) -> list[dict[str, Any]]:
    return [r for r in results if r["spec"].study == study and r["spec"].label == label]


def _mean_curve(runs: list[dict[str, np.ndarray]], key: str) -> tuple[np.ndarray, np.ndarray]:
    n = min(len(r[key]) for r in runs)
    stack = np.stack([r[key][:n] for r in runs])
    return stack.mean(axis=0), stack.std(axis=0)


def _smooth(x: np.ndarray, w: int = 10) -> np.ndarray:
    if len(x) < w:
        return x
    return np.convolve(x, np.ones(w) / w, mode="valid")


def _first(values: list[float], budget: int) -> str:
    """An episode number across seeds: mean ± CI, how many seeds got there, or never."""
    k = sum(math.isfinite(v) for v in values)
    if k == 0:
        return f"never in {budget}"
    text = fmt_ci(values, 0)
    return text if k == len(values) else f"{text} ({k}/{len(values)} seeds)"


def _reachability(figures: Path, tunnel: Path) -> str:
    """The search of ``tools/tcb_reachability.py`` on this network, if it was run on it."""
    import json

    how = (
        "Whether TCB's actions can pass a junction at all is a question for a search, not for "
        "training: `tools/tcb_reachability.py --scenario network --json docs/reachability.json` "
        "tries every sequence of agent decisions on copies of the environment (pruning crashes "
        "and states already seen) and drives the route with the continuous pure-pursuit "
        "controller for comparison"
    )
    key = json.loads((tunnel / "manifest.json").read_text())["cache_key"]
    if not figures.is_file() or json.loads(figures.read_text())["tunnel_cache_key"] != key:
        return how + "; it has not been run on this tunnel.\n"
    f = json.loads(figures.read_text())
    passed = [i + 1 for i, ok in enumerate(f["junctions_passed"]) if ok]
    never = [i + 1 for i, ok in enumerate(f["junctions_passed"]) if not ok]
    pursuit = f["pursuit"]
    text = (
        how
        + f". On this network it {'explored every distinct state' if f['exhausted'] else 'stopped'}"
        f" after {f['decisions_tried']:,} decisions ({f['seconds'] / 60:.0f} min): "
        + (f"some sequence passes intersection {', '.join(map(str, passed))}" if passed else "")
        + (", " if passed and never else "")
        + (f"none passes intersection {', '.join(map(str, never))}" if never else "")
        + f" (the furthest gets {f['furthest_m']:.1f} m along the route); pure pursuit on the "
        f"drivable path gets {pursuit['progress_m']:.1f} of {pursuit['route_length_m']:.1f} m "
        f"with {pursuit['crash_steps']} crash steps and at most "
        f"{pursuit['max_articulation_deg']:.0f}° of articulation."
    )
    if never and pursuit["crash_steps"] == 0:
        text += (
            " So the tunnel is drivable and the limit is the hand-over: TCB gives the agent "
            "control only where the radar pattern breaks, and from there 20° one-second steps "
            "cannot bring the articulation round in time for the sharper second curve."
        )
    return text + "\n"


def _last_episodes(root: str, n: int = 10) -> list[tuple[str, list[str], list[str]]]:
    logs = Run(Path(root)).episode_logs()[-n:]
    names = _action_names(root)
    out = []
    for log in logs:
        acts = [names[a] for a in log.actions if a is not None]
        score = sum(s.reward for s in log.steps if s.driver == "agent")
        out.append((str(log.episode), acts, [f"{score:.2f}"]))
    return out


def _action_names(root: str) -> list[str]:
    cfg = Run(Path(root)).experiment()
    return TASKS[cfg.env.action_set].action_names()


def manual_row(experiment: str) -> tuple[str, list[str], list[str]]:
    """The wall-follower's drive of a scenario, as the paper's DQN actions ("manual" row):
    a step that turns the articulation left or right shows as that turn, otherwise forward."""
    cfg = load_experiment(experiment)
    env = EpisodeHistory(LhdTunnelEnv(cfg.env, follower_action=True))
    ep = rollout(env, follower_policy(env), seed=0)
    acts, before = [], 0.0
    for step in ep.steps:
        turn = step.articulation - before
        before = step.articulation
        acts.append(
            "left" if turn > math.radians(1) else "right" if turn < -math.radians(1) else "forward"
        )
    outcome = "" if ep.success else " (did not reach the goal)"
    score = ep.episode_return

    return "manual (wall-follower)", acts, [f"{score:.2f}{outcome}"]


def write_report(
    plan: Plan,
    results: list[dict[str, Any]],
    out: Path,
    runtime: float,
    quick: bool,
    command: str,
    where: str,
) -> Path:
    plt = _plt()
    figs = out / "figures"
    md: list[str] = []
    add = md.append
    add("# Reproducing the paper's experiments\n")
    add(
        "Generated by `"
        + command
        + "`"
        + (
            " (quick mode: one seed, a few episodes — the "
            "numbers below only show the machinery works)"
            if quick
            else ""
        )
        + ".\n"
    )
    rows_of = {r["name"]: load_rows(r["root"]) for r in results}
    training = sum(float(rows["wall_time"].sum()) for rows in rows_of.values())
    reused = sum(bool(r.get("cached")) for r in results)
    add(
        f"Runs: {len(results)}; seeds per group: {plan.seeds}. Training took "
        f"{training / 60:.0f} min of process time in all (the runs' own wall-clocks, "
        f"{where}); this invocation took {runtime / 60:.1f} min"
        + (f", reusing {reused} finished runs" if reused else "")
        + f", on {versions()['machine']}. Versions: "
        + ", ".join(f"{k} {v}" for k, v in versions().items() if k != "machine")
        + ".\n"
    )
    add(
        "Every run is `lhd train --config configs/experiments/<name>.toml seed=<s> ...` with the "
        "overrides listed per study; each writes `runs/paper/<study>-<label>-seed<s>/` "
        "(CSV, TensorBoard, policy). Intervals are 95 % t intervals across seeds.\n"
    )

    for section in (_hidden_layer_sweep, _turning, _robustness):
        section(add, plan, results, rows_of, figs, out, plt)
    add(
        "Beside and beyond the paper (hand-overs in time, the stable learner preset, one policy "
        "for many routes): [beyond_the_paper.md](beyond_the_paper.md); TCB-DQN told its route on "
        "the network: `tools/run lhd experiment network` writes `network_dispatch.md`.\n"
    )
    add(learner.results_section(out))
    add(any_route.results_section(out))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.md"
    tmp = out / ".results.md.tmp"
    tmp.write_text("\n".join(line for line in md if line is not None) + "\n")
    os.replace(tmp, path)
    return path


def _hidden_layer_sweep(
    add: Callable[[str], None],
    plan: Plan,
    results: list[dict[str, Any]],
    rows_of: dict[str, dict[str, np.ndarray]],
    figs: Path,
    out: Path,
    plt: Any,
) -> None:
    """The paper's Sec. 3.1.1: the hidden-layer sweep on the straight drift."""
    add("## 1. Hidden-layer sweep (Sec. 3.1.1, Tables 3-5, Figs. 12-13)\n")
    add(
        f"DQN, Eq. 7, straight drift (`configs/experiments/dqn_straight.toml`, "
        f"`dqn.hidden=<n> episodes={plan.sweep_episodes}`); batch 32, learning rate 0.01, "
        f"discount 0.9, memory 100 (Table 3). Scores of episodes {plan.window[0]}-"
        f"{plan.window[1]} of every seed, pooled per group:\n"
    )
    add(
        "| neurons | mean | std | min | median | max | mean per seed (95 % CI) "
        "| paper mean | paper std |"
    )
    add("|---|---|---|---|---|---|---|---|---|")
    a, b = plan.window
    box, labels, seed_means = [], [], {}
    for n in plan.neurons:
        runs = _by(results, "sweep", f"h{n}")
        seed_scores = [rows_of[r["name"]]["return"][a : b + 1] for r in runs]
        pooled = np.concatenate(seed_scores) if seed_scores else np.zeros(0)
        box.append(pooled)
        labels.append(str(n))
        seed_means[n] = [float(s.mean()) for s in seed_scores]
        p = PAPER["table4"].get(n)
        add(
            f"| {n} | {pooled.mean():.2f} | {pooled.std(ddof=1) if len(pooled) > 1 else 0:.2f} | "
            f"{pooled.min():.2f} | {np.median(pooled):.2f} | {pooled.max():.2f} | "
            f"{fmt_ci(seed_means[n], 2)} | " + (f"{p[0]:.2f} | {p[1]:.2f} |" if p else " | |")
        )
    fig, (ax, axp) = plt.subplots(1, 2, figsize=(11, 4))
    ax.boxplot(box, tick_labels=labels)
    ax.set_xlabel("hidden neurons")
    ax.set_ylabel(f"episode score, episodes {a}-{b}")
    ax.set_title(f"ours: {plan.seeds} seed(s) pooled")
    paper_stats = [
        {
            "label": str(n),
            "med": v[3],
            "q1": v[0] - v[1],
            "q3": v[0] + v[1],
            "whislo": v[2],
            "whishi": v[4],
            "mean": v[0],
            "fliers": [],
        }
        for n, v in PAPER["table4"].items()
    ]
    axp.bxp(paper_stats, showmeans=True)
    axp.set_xlabel("hidden neurons")
    axp.set_title("paper (Fig. 13 redrawn from Table 4)")
    axp.text(
        0.02,
        0.02,
        "box: mean ± std, whiskers: min-max, line: median, ▲: mean",
        transform=axp.transAxes,
        fontsize=8,
    )
    fig.suptitle("Hidden-layer sweep: scores of the final episodes")
    add(f"\n![sweep box plot]({_save(fig, figs / 'sweep_boxplot.png')})\n")
    add(
        "The paper's figure is a box plot of its single run per group; the right panel redraws "
        "it from the statistics of its Table 4 (the paper gives no quartiles).\n"
    )
    fig, ax = plt.subplots(figsize=(8, 4))
    for n in plan.neurons:
        runs = [rows_of[r["name"]] for r in _by(results, "sweep", f"h{n}")]
        mean, _ = _mean_curve(runs, "return")
        ax.plot(_smooth(mean), label=f"{n} neurons")
    ax.axvspan(a, b, color="0.9", zorder=0, label=f"episodes {a}-{b}")
    ax.set_xlabel("episode")
    ax.set_ylabel("score (mean over seeds, 10-episode average)")
    ax.legend()
    ax.set_title("Training curves by hidden-layer size (cf. Fig. 12)")
    add(f"![sweep curves]({_save(fig, figs / 'sweep_curves.png')})\n")
    group_mean = {n: float(np.mean(box[i])) for i, n in enumerate(plan.neurons)}
    best = max(plan.neurons, key=group_mean.__getitem__)
    gap = max(group_mean.values()) - min(group_mean.values())
    seed_spread = max((float(np.ptp(v)) for v in seed_means.values() if len(v) > 1), default=0.0)
    add(
        f"The best group here has {best} neurons (mean {group_mean[best]:.2f}); the paper's "
        "Table 4 picks 15 (mean 3.08, std 0.46). Why they differ: the groups' means here lie "
        f"within {gap:.2f} points of each other, while one group's mean moves by up to "
        f"{seed_spread:.2f} points from one seed to another, "
        + (
            "so the choice of group is decided by the seed as much as by the layer size; "
            if seed_spread >= gap
            else "so the layer size matters more than the seed; "
        )
        + "the paper's 18-point spread between groups comes from one run per group. Our "
        "drift, start and goal also differ, and our machine is "
        "a multibody model whose speed builds up at 1 m/s², so the number of steps to the goal "
        "(the main term of Eq. 7) is not theirs.\n"
    )
    h15 = _by(results, "sweep", "h15") or _by(results, "sweep", f"h{plan.neurons[-1]}")
    if h15:
        add(
            "Final training episodes of the 15-neuron group, seed 0 (cf. Table 5); the first row "
            "is the wall-follower driving the same scenario:\n"
        )
        add(actions_table([manual_row("dqn_straight"), *_last_episodes(h15[0]["root"])]) + "\n")


def _turning(
    add: Callable[[str], None],
    plan: Plan,
    results: list[dict[str, Any]],
    rows_of: dict[str, dict[str, np.ndarray]],
    figs: Path,
    out: Path,
    plt: Any,
) -> None:
    """Secs. 3.1.2 and 3.2.1: DQN against TCB-DQN at the intersection."""
    add(
        "## 2. Turning: DQN (Eq. 8) against TCB-DQN (Eq. 9) (Secs. 3.1.2, 3.2.1, Tables 6-7, "
        "Figs. 14-15)\n"
    )
    add(
        f"Intersection scene, route turning right. DQN: `dqn_intersection.toml episodes="
        f"{plan.turning_dqn_episodes}`; TCB-DQN: `tcb_dqn_intersection.toml episodes="
        f"{plan.turning_tcb_episodes}`. Convergence criterion: {CONVERGENCE}.\n"
    )
    conv: dict[str, list[float]] = {}
    wall: dict[str, list[float]] = {}
    total_wall: dict[str, list[float]] = {}
    stable: dict[str, list[float]] = {}
    labels = ("dqn", "tcb", "dqn_stable", "tcb_stable")
    for label in labels:
        conv[label], wall[label], total_wall[label], stable[label] = [], [], [], []
        for r in _by(results, "turning", label):
            rows = rows_of[r["name"]]
            c = converged_at(rows["success"])
            conv[label].append(math.nan if c is None else float(c))
            st = converged_at(rows["success"], to_the_end=True)
            stable[label].append(math.nan if st is None else float(st))
            cum = np.cumsum(rows["wall_time"])
            wall[label].append(math.nan if c is None else float(cum[min(c, len(cum) - 1)]))
            total_wall[label].append(float(cum[-1]))
    add(
        "| | episodes to convergence | wall-clock to convergence [s] | seeds converged | "
        "stable to the end from | final success rate (last 20) | paper |"
    )
    add("|---|---|---|---|---|---|---|")
    budget = {"dqn": plan.turning_dqn_episodes, "tcb": plan.turning_tcb_episodes}
    budget.update(dqn_stable=budget["dqn"], tcb_stable=budget["tcb"])
    for label, name, paper in (
        ("dqn", "DQN", "about 450 episodes"),
        ("tcb", "TCB-DQN", "about 100 episodes; 77 % less time"),
        ("dqn_stable", "DQN, stable learner (beside the paper)", ""),
        ("tcb_stable", "TCB-DQN, stable learner (beside the paper)", ""),
    ):
        runs = _by(results, "turning", label)
        if not runs:
            continue
        final = [float(rows_of[r["name"]]["success"][-20:].mean()) for r in runs]
        ok = sum(math.isfinite(c) for c in conv[label])
        add(
            f"| {name} | {_first(conv[label], budget[label])} | {fmt_ci(wall[label], 0)} | "
            f"{ok}/{len(runs)} | {_first(stable[label], budget[label])} | {fmt_ci(final, 2)} | "
            f"{paper} |"
        )
    add(
        "\nThe stable learner preset (`dqn=stable`, `configs/learners/stable.toml`: Double DQN, "
        "Huber loss, 64 neurons, memory 20,000, batch 64, learning rate 0.001, target network "
        "every 200 learning steps) runs beside the paper's Table 3 settings on the same "
        "budgets; the paper's rows keep Table 3. `dqn=stable` replaces the experiment's whole "
        "learner table, its exploration schedule too: the stable rows explore over the "
        "default 1,500 agent decisions where the paper rows explore over the experiment's "
        "(400 for TCB-DQN, 6,000 for DQN on the intersection; 3,000 for TCB-DQN on the "
        "network), so they differ in exploration as well as in the learner "
        "(`dqn.preset=stable` keeps the experiment's schedule).\n"
    )
    md_dqn, md_tcb = ci95(wall["dqn"])[0], ci95(wall["tcb"])[0]
    all_dqn = ci95(total_wall["dqn"])[0]
    if math.isfinite(md_dqn) and math.isfinite(md_tcb) and md_dqn > 0:
        add(
            f"\nTraining time to convergence is {100 * (1 - md_tcb / md_dqn):.0f} % shorter with "
            "TCB-DQN (the paper: 77 %).\n"
        )
    elif math.isfinite(md_tcb) and not math.isfinite(md_dqn) and all_dqn > 0:
        add(
            f"\nTCB-DQN converged (where it did) after {md_tcb:.0f} s on average; DQN did not "
            f"converge within its whole {budget['dqn']}-episode budget ({all_dqn:.0f} s on "
            f"average), so TCB-DQN saves at least {100 * (1 - md_tcb / all_dqn):.0f} % of the "
            "training time (the paper: 77 %).\n"
        )
    else:
        add(
            "\nNot every run converged by the criterion within its budget, so no time reduction "
            "is stated; the wall-clock of the whole budgets was "
            f"{fmt_ci(total_wall['dqn'], 0)} s (DQN) and "
            f"{fmt_ci(total_wall['tcb'], 0)} s (TCB-DQN).\n"
        )
    fig, ax = plt.subplots(figsize=(8, 4))
    pt = PAPER["turning"]
    colours = {}
    for label, name, paper_ep in (
        ("dqn", "DQN (Eq. 8)", pt["dqn_converged"]),
        ("tcb", "TCB-DQN (Eq. 9)", pt["tcb_converged"]),
        ("dqn_stable", "DQN, stable learner", None),
        ("tcb_stable", "TCB-DQN, stable learner", None),
    ):
        runs = [rows_of[r["name"]] for r in _by(results, "turning", label)]
        if runs:
            mean, _ = _mean_curve(runs, "success")
            base = label.split("_")[0]
            (line,) = ax.plot(
                _smooth(mean, 20),
                label=name,
                color=colours.get(base),
                ls="--" if base in colours else "-",
            )
            colours.setdefault(base, line.get_color())
            if paper_ep is not None:
                ax.axvline(paper_ep, ls=":", color=line.get_color(), label=f"paper: {name} stable")
    ax.set_xlabel("episode")
    ax.set_ylabel("success rate (20-episode average, mean over seeds)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend()
    ax.set_title("Learning to turn at the intersection (cf. Figs. 14-15)")
    add(f"![turning curves]({_save(fig, figs / 'turning_success.png')})\n")
    for label, table in (("dqn", "6"), ("tcb", "7")):
        runs = _by(results, "turning", label)
        if runs:
            add(f"Final training episodes, {label.upper()}, seed 0 (cf. Table {table}):\n")
            add(actions_table(_last_episodes(runs[0]["root"])) + "\n")
    reach = {
        label: [float(rows_of[r["name"]]["progress"].max()) for r in _by(results, "turning", label)]
        for label in ("dqn", "tcb")
    }
    add(
        "Why they differ: the paper's TCB scores count only the agent's steps (Table 7: four "
        "steps and +20 give 16); ours sum every step's reward into the agent's transitions, as the "
        "hand-over requires, so the `agent_return` column of `episodes.csv` is the comparable "
        f"score. The furthest any episode got along the route was {fmt_ci(reach['dqn'], 1)} m "
        f"with DQN and {fmt_ci(reach['tcb'], 1)} m with TCB-DQN (mean over seeds). Our machine "
        "turns on real tyres, with a 5.6 m front-axle radius at full lock and a rear frame that "
        "swings wide, inside 5 m drifts: one wrong one-second decision in the turn puts a frame "
        "on the wall and ends the episode, which the paper's kinematic UE4 model, moved by "
        "coordinate transforms, did not have to learn.\n"
    )


def _robustness(
    add: Callable[[str], None],
    plan: Plan,
    results: list[dict[str, Any]],
    rows_of: dict[str, dict[str, np.ndarray]],
    figs: Path,
    out: Path,
    plt: Any,
) -> None:
    """Sec. 3.2.2: the two-intersection network."""
    add("## 3. Robustness: the two-intersection network (Sec. 3.2.2, Figs. 16-17)\n")
    add(
        f"TCB-DQN with Eq. 10 (`tcb_dqn_network.toml episodes={plan.network_tcb_episodes}`) and "
        f"pure DQN with Eq. 10 on a budget of {plan.network_dqn_episodes} episodes "
        "(`dqn_network.toml`). An intersection counts as passed when the front axle gets 5 m "
        "beyond it along the route.\n"
    )
    net = load_experiment("tcb_dqn_network")
    env = make_env(net.env, net.algorithm)
    lhd = inner(env)
    route = lhd.scenario.route
    junction_s = lhd.scenario.junctions_along_route()
    add(
        "| | 1st intersection first passed | 2nd intersection first passed | goal first reached | "
        "converged | seeds converged |"
    )
    add("|---|---|---|---|---|---|")
    furthest: dict[str, list[float]] = {}
    for label, name, budget in (
        ("tcb", "TCB-DQN", plan.network_tcb_episodes),
        ("dqn", "DQN", plan.network_dqn_episodes),
        ("tcb_stable", "TCB-DQN, stable learner (beside the paper)", plan.network_tcb_episodes),
    ):
        if not _by(results, "robustness", label):
            continue
        firsts = [[], [], []]
        convs = []
        furthest[name] = [
            float(rows_of[r["name"]]["progress"].max()) for r in _by(results, "robustness", label)
        ]
        for r in _by(results, "robustness", label):
            rows = rows_of[r["name"]]
            for k, s in enumerate(junction_s[:2]):
                e = first_episode(rows["progress"] > s + 5.0)
                firsts[k].append(math.nan if e is None else float(e))
            e = first_episode(rows["success"] > 0)
            firsts[2].append(math.nan if e is None else float(e))
            c = converged_at(rows["success"])
            convs.append(math.nan if c is None else float(c))
        n_ok = sum(math.isfinite(c) for c in convs)
        add(
            f"| {name} | "
            + " | ".join(_first(v, budget) for v in (*firsts, convs))
            + f" | {n_ok}/{len(convs)} |"
        )
    p = PAPER["robustness"]
    add(
        f"| paper, TCB-DQN | about {p['first_intersection']} | "
        f"about {p['second_intersection']} | | about {p['converged']} | |"
    )
    add(f"| paper, DQN | | never in {p['dqn_budget']} | | | |\n")
    fig, (ax, axs) = plt.subplots(1, 2, figsize=(12, 4))
    for label, name in (
        ("tcb", "TCB-DQN (Eq. 10)"),
        ("dqn", "DQN (Eq. 10)"),
        ("tcb_stable", "TCB-DQN, stable learner"),
    ):
        runs = [rows_of[r["name"]] for r in _by(results, "robustness", label)]
        if runs:
            best = np.stack([np.maximum.accumulate(r["progress"]) for r in runs])
            mean, _ = _mean_curve(runs, "progress")
            (line,) = ax.plot(_smooth(mean, 20), label=f"{name}, 20-episode average")
            ax.plot(
                best.mean(axis=0),
                color=line.get_color(),
                ls="--",
                lw=1,
                label=f"{name}, furthest so far",
            )
            score, _ = _mean_curve(runs, "return")
            axs.plot(_smooth(score, 20), label=name)
    for k, s in enumerate(junction_s[:2], 1):
        ax.axhline(s + 5.0, color="0.6", lw=0.8)
        ax.text(0, s + 5.0, f" intersection {k} passed", fontsize=8, va="bottom")
    for a_ in (ax, axs):
        for key, what in (
            ("first_intersection", "1st"),
            ("second_intersection", "2nd"),
            ("converged", "converged"),
        ):
            a_.axvline(p[key], ls=":", color="0.4")
            a_.text(
                p[key],
                0.98,
                f" paper: {what}",
                transform=a_.get_xaxis_transform(),
                fontsize=8,
                va="top",
                rotation=90,
            )
        a_.set_xlabel("episode")
    ax.set_ylabel("distance along the route [m] (mean over seeds)")
    ax.set_title("progress along the route")
    ax.legend(fontsize=8, loc="center right")
    axs.set_ylabel("score (20-episode average, mean over seeds)")
    axs.set_title("score (cf. Fig. 16)")
    axs.legend(fontsize=8)
    fig.suptitle("Two-intersection network")
    add(f"![network curves]({_save(fig, figs / 'network_curves.png')})\n")
    tcb = _by(results, "robustness", "tcb")
    if tcb:
        logs = Run(Path(tcb[0]["root"])).episode_logs()
        path = trajectories_png(
            lhd.model,
            stages_of(logs, n_stages=8, per_stage=3),
            figs / "network_trajectories.png",
            title="TCB-DQN on the network by stage of training (cf. Fig. 17)",
            goal=lhd.scenario.goal,
            mid=lhd.scenario.mid,
        )
        add(f"![network trajectories](figures/{path.name})\n")
        add("Blue: the wall-follower drove; yellow: the DQN decided (as in the paper's Fig. 17).\n")
    if len(junction_s) > 1:
        add(
            f"The furthest any episode got along the {route.length:.0f} m route (front axle; "
            f"the intersections are at {junction_s[0]:.0f} m and {junction_s[1]:.0f} m): "
            + "; ".join(f"{k} {fmt_ci(v, 1)} m" for k, v in furthest.items())
            + " (mean over seeds).\n"
        )
    add(_reachability(out / "reachability.json", Path(lhd.scenario.tunnel).parent))
    decay = load_experiment("tcb_dqn_network").dqn.epsilon_decay
    add(
        "Why they differ: the paper reports one training run and no exploration schedule; "
        f"ours decays epsilon over {decay:,} agent decisions, and the episode at which a "
        "junction is first passed follows from that schedule and from how many decisions each "
        "junction takes. Our synthetic network is not the paper's scanned mine: its "
        f"intersections lie {junction_s[1] - junction_s[0]:.0f} m apart along the route "
        "(the LHD is 10.8 m long and its rear frame swings wide in a turn), and pure DQN must "
        "also learn to drive the straight drifts that the wall-follower drives for TCB-DQN.\n"
        if len(junction_s) > 1
        else "Why they differ: the route graph of this network shows fewer than two junctions "
        "on the route, so the stages cannot be compared.\n"
    )

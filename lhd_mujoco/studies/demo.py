"""The main job (``lhd demo``, the README's first command): the paper's headline run end to end
on the bundled default — build the intersection tunnel from its synthetic scan, train TCB-DQN,
evaluate it, and write the recording, the training curve and the trajectories."""

from __future__ import annotations

import time
from pathlib import Path

from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.learning.evaluate import evaluate
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import train
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.viz.plots import stages_of, trajectories_png


def run_demo(
    out: Path, experiment: str = "tcb_dqn_intersection", episodes: int | None = None
) -> int:
    t0 = time.perf_counter()
    # one process, learning online as the paper's DQN: the demo's figures (README) are then
    # those of every machine, whatever its core count (workers = 0 would make them depend on it)
    overrides = ["workers=1", *([f"episodes={episodes}"] if episodes else [])]
    cfg = load_experiment(experiment, overrides)
    print(
        f"[1/4] tunnel: {cfg.env.scenario.tunnel} "
        "(built from its scan through the import pipeline on first use, then cached)"
    )
    env = make_env(cfg.env, cfg.algorithm)  # resolving the scenario builds or reuses the tunnel
    lhd = inner(env)
    print(
        f"      {lhd.model.ngeom} geoms; start {lhd.scenario.start[:2].round(1)}, "
        f"goal {lhd.scenario.goal[:2].round(1)} ({time.perf_counter() - t0:.0f} s)"
    )
    root = out / cfg.name
    print(f"[2/4] training {cfg.algorithm} for {cfg.episodes} episodes -> {root}")
    run = train(cfg, root, force=True)
    print(f"[3/4] evaluating the greedy policy ({cfg.eval_episodes} episodes)")
    report = evaluate(root, episodes=cfg.eval_episodes)
    print("\n".join("      " + line for line in report.lines()))
    print("\n" + report.table() + "\n")
    print("[4/4] pictures")
    logs = Run(root).episode_logs()
    fig = trajectories_png(
        lhd.model,
        stages_of(logs),
        root / "trajectories.png",
        title=f"{cfg.name}: trajectories by stage of training",
        goal=lhd.scenario.goal,
        mid=lhd.scenario.mid,
    )
    print(f"      training curve {run.curve}\n      trajectories   {fig}")
    print(
        f"      recordings     {run.recording} and {root / 'eval' / 'eval.rrd'} "
        f"(lhd replay FILE.rrd)"
    )
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0 if report.summary["success_rate"] > 0 else 1

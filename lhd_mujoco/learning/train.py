"""Headless, seeded DQN and TCB-DQN training (``lhd train``).

A run writes ``runs/<name>/``: ``config.json`` (the resolved experiment), ``episodes.csv`` (one
row per episode), ``tb/`` (TensorBoard scalars), ``checkpoints/`` (everything a resumed run needs
to continue identically), ``episodes.jsonl.gz`` (every episode's step log, for replay),
``training.rrd`` (the rerun recording), and at the end ``policy.pt`` (state dict and metadata),
``policy.onnx`` and ``curve.png``.
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import json
import logging
import math
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lhd_mujoco import paths
from lhd_mujoco.config import ExperimentCfg, from_dict, to_dict
from lhd_mujoco.envs.make import action_names, inner, make_env
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.learning.dqn import DQNAgent, QNetwork
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import Recorder, recording
from lhd_mujoco.viz.plots import save_curve

CSV_FIELDS = [
    "episode",
    "return",
    "agent_return",
    "length",
    "agent_steps",
    "follower_steps",
    "success",
    "crash",
    "mid_reached",
    "final_distance",
    "progress",
    "sim_time",
    "epsilon",
    "loss",
    "q_mean",
    "wall_time",
]
#: Per-episode environment seeds: ``SEED_STRIDE * seed + episode``.
SEED_STRIDE = 100_003


class RunExistsError(RuntimeError):
    pass


def episode_seed(cfg: ExperimentCfg, episode: int) -> int:
    return SEED_STRIDE * cfg.seed + episode


def _atomic_torch_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


@dataclasses.dataclass
class EpisodeResult:
    row: dict[str, Any]
    log: EpisodeLog


def run_episode(
    env,
    agent: DQNAgent,
    cfg: ExperimentCfg,
    episode: int,
    seed: int,
    greedy: bool = False,
    recorder: Recorder | None = None,
    learn: bool = True,
) -> EpisodeResult:
    """One episode of the shared rollout loop: act, store transitions and learn (unless
    ``greedy`` / not ``learn``), and stream it to ``recorder``."""
    lhd = inner(env)
    names = action_names(env)
    losses, qs = [], []

    def on_transition(obs, action, reward, obs2, terminated, info) -> None:
        stats = agent.observe(obs, action, reward, obs2, terminated, int(info.get("tcb_steps", 1)))
        if stats is not None:
            losses.append(stats.loss)
            qs.append(stats.q_mean)

    on_step = None
    if recorder is not None:
        recorder.log_world(lhd)
        recorder.begin_episode(episode)

        def on_step(e, record, q) -> None:
            recorder.log_step(e, record, episode, q, names)

    ep = rollout(
        env,
        lambda obs: agent.act(obs, greedy=greedy),
        seed,
        on_transition=on_transition if learn else None,
        on_step=on_step,
    )
    info = ep.final_info
    row = {
        "episode": episode,
        "return": ep.episode_return,
        "agent_return": ep.agent_return,
        "length": len(ep.steps),
        "agent_steps": ep.agent_steps,
        "follower_steps": ep.follower_steps,
        "success": int(ep.success),
        "crash": int(ep.crashed),
        "mid_reached": int(ep.mid_reached),
        "final_distance": float(info["distance_to_goal"]),
        "progress": ep.progress,
        "sim_time": ep.sim_time,
        "epsilon": agent.epsilon,
        "loss": float(np.mean(losses)) if losses else math.nan,
        "q_mean": float(np.mean(qs)) if qs else math.nan,
        "wall_time": ep.wall_time,
    }
    log = EpisodeLog.from_episode(
        ep, to_dict(lhd.cfg), episode, success=ep.success, crashed=ep.crashed
    )
    if recorder is not None:
        recorder.end_episode(episode, ep.episode_return)
    return EpisodeResult(row, log)


class Run:
    """The files of one training run."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.config = root / "config.json"
        self.csv = root / "episodes.csv"
        self.logs = root / "episodes.jsonl.gz"
        self.checkpoints = root / "checkpoints"
        self.policy = root / "policy.pt"
        self.onnx = root / "policy.onnx"
        self.curve = root / "curve.png"
        self.recording = root / "training.rrd"
        self.tb = root / "tb"

    def experiment(self) -> ExperimentCfg:
        if not self.config.is_file():
            raise FileNotFoundError(f"{self.root}: not a training run (no config.json)")
        return from_dict(ExperimentCfg, json.loads(self.config.read_text()), where=str(self.config))

    def latest_checkpoint(self) -> Path | None:
        found = sorted(self.checkpoints.glob("episode_*.pt"))
        return found[-1] if found else None

    def rows(self) -> list[dict[str, Any]]:
        if not self.csv.is_file():
            return []
        with self.csv.open() as f:
            return list(csv.DictReader(f))

    def episode_logs(self) -> list[EpisodeLog]:
        if not self.logs.is_file():
            return []
        out = []
        with gzip.open(self.logs, "rt") as f:
            for line in f:
                out.append(EpisodeLog.from_json(json.loads(line)))
        return out

    def episode_log(self, episode: int) -> EpisodeLog:
        for log in self.episode_logs():
            if log.episode == episode:
                return log
        raise KeyError(f"{self.logs}: no episode {episode}")


def _truncate_run(run: Run, last_episode: int) -> None:
    """Drop the rows and logs a run wrote after its last checkpoint (before resuming)."""
    rows = [r for r in run.rows() if int(r["episode"]) <= last_episode]
    tmp = run.csv.with_name(".episodes.csv.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, run.csv)
    logs = [log for log in run.episode_logs() if log.episode <= last_episode]
    tmp = run.logs.with_name(".episodes.jsonl.gz.tmp")
    with gzip.open(tmp, "wt") as f:
        for log in logs:
            f.write(json.dumps(log.to_json()) + "\n")
    os.replace(tmp, run.logs)


def export_policy(agent: DQNAgent, env, cfg: ExperimentCfg, run: Run) -> None:
    """``policy.pt`` (plain dict: loads with ``weights_only=True``) and ``policy.onnx``."""
    lhd = inner(env)
    meta = {
        "state_dict": agent.q.state_dict(),
        "n_inputs": int(env.observation_space.shape[0]),
        "n_actions": int(env.action_space.n),
        "hidden": cfg.dqn.hidden,
        "observation_names": lhd.observation_names(),
        "action_names": action_names(env),
        "experiment": to_dict(cfg),
    }
    _atomic_torch_save(meta, run.policy)
    model = agent.q.eval()
    dummy = torch.zeros(1, meta["n_inputs"])
    tmp = run.onnx.with_name(".policy.onnx.tmp")
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # the exporter logs about optional torchvision operators
    with warnings.catch_warnings():  # torch's own exporter internals, not ours
        warnings.filterwarnings("ignore", message=".*LeafSpec.*", category=FutureWarning)
        torch.onnx.export(
            model,
            (dummy,),
            str(tmp),
            input_names=["state"],
            output_names=["q_values"],
            dynamic_shapes=({0: torch.export.Dim("batch")},),
            dynamo=True,
            verbose=False,
        )
    quiet.setLevel(level)
    os.replace(tmp, run.onnx)


def load_policy(path: Path) -> tuple[QNetwork, dict[str, Any]]:
    """The greedy Q-network of a finished run and its metadata."""
    meta = torch.load(path, weights_only=True)
    q = QNetwork(meta["n_inputs"], meta["n_actions"], meta["hidden"])
    q.load_state_dict(meta["state_dict"])
    return q.eval(), meta


def train(
    cfg: ExperimentCfg,
    root: Path | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    record: str | None = None,
) -> Run:
    """Train ``cfg``; with ``resume`` continue the run in ``root`` from its last checkpoint."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    run = Run(root or paths.RUNS_DIR / cfg.name)
    start = 0
    state = None
    if resume:
        cfg = run.experiment()
        ckpt = run.latest_checkpoint()
        if ckpt is not None:
            state = torch.load(ckpt, weights_only=True)
            start = int(state["episode"]) + 1
            _truncate_run(run, start - 1)
    elif run.config.exists() and not force:
        raise RunExistsError(f"{run.root}: a run is already there (use --resume or --force)")
    elif force and run.root.exists():
        import shutil

        shutil.rmtree(run.root)
    run.root.mkdir(parents=True, exist_ok=True)
    run.checkpoints.mkdir(exist_ok=True)
    _atomic_write_text(run.config, json.dumps(to_dict(cfg), indent=2))

    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    env = make_env(cfg.env, cfg.algorithm)
    lhd = inner(env)
    agent = DQNAgent(
        env.observation_space.shape[0],
        env.action_space.n,
        cfg.dqn,
        cfg.seed,
        lhd.observation_scale(),
    )
    if state is not None:
        agent.load_state_dict(state["agent"])
    writer = SummaryWriter(str(run.tb), purge_step=start if start else None)
    new_csv = not run.csv.exists() or start == 0
    mode = record if record is not None else cfg.record
    target = {"file": run.recording, "none": None}.get(mode, mode)
    if target == run.recording and start > 0:
        target = run.root / f"training_from_{start:05d}.rrd"  # the first part stays readable
    t_start = time.perf_counter()
    decisions = 0
    with (
        recording(target, f"{cfg.name}-train", cfg.rerun_url) as recorder,
        run.csv.open("w" if new_csv else "a", newline="") as fcsv,
        gzip.open(run.logs, "wt" if start == 0 else "at") as flogs,
    ):
        w = csv.DictWriter(fcsv, CSV_FIELDS)
        if new_csv:
            w.writeheader()
        bar = tqdm(
            range(start, cfg.episodes),
            mininterval=0.2 if sys.stderr.isatty() else 10.0,
            initial=start,
            total=cfg.episodes,
            disable=not progress,
            desc=cfg.name,
            unit="ep",
            dynamic_ncols=True,
        )
        recent: list[float] = []
        try:
            for ep in bar:
                rec = recorder if recorder is not None and ep % cfg.record_every == 0 else None
                result = run_episode(env, agent, cfg, ep, episode_seed(cfg, ep), recorder=rec)
                row = result.row
                w.writerow(row)
                fcsv.flush()
                flogs.write(json.dumps(result.log.to_json()) + "\n")
                decisions += row["agent_steps"]
                recent = ([*recent, row["return"]])[-20:]
                for tag, key in (
                    ("charts/episodic_return", "return"),
                    ("charts/episodic_length", "length"),
                    ("charts/success", "success"),
                    ("charts/crash", "crash"),
                    ("charts/epsilon", "epsilon"),
                    ("charts/agent_steps", "agent_steps"),
                    ("charts/follower_steps", "follower_steps"),
                    ("losses/td_loss", "loss"),
                    ("losses/q_values", "q_mean"),
                ):
                    if not (isinstance(row[key], float) and math.isnan(row[key])):
                        writer.add_scalar(tag, row[key], ep)
                elapsed = time.perf_counter() - t_start
                writer.add_scalar("charts/SPS", decisions / max(elapsed, 1e-9), ep)
                bar.set_postfix(
                    ret=f"{row['return']:.1f}",
                    mean20=f"{np.mean(recent):.1f}",
                    ok=row["success"],
                    eps=f"{agent.epsilon:.2f}",
                    dps=f"{decisions / max(elapsed, 1e-9):.0f}",
                )
                last = ep == cfg.episodes - 1
                if last or (cfg.checkpoint_every and (ep + 1) % cfg.checkpoint_every == 0):
                    fcsv.flush()
                    flogs.flush()
                    _atomic_torch_save(
                        {"episode": ep, "agent": agent.state_dict(), "config": to_dict(cfg)},
                        run.checkpoints / f"episode_{ep:05d}.pt",
                    )
        finally:
            bar.close()
            writer.close()
    export_policy(agent, env, cfg, run)
    save_curve(run.rows(), run.curve, f"{cfg.name} ({cfg.algorithm}, seed {cfg.seed})")
    return run

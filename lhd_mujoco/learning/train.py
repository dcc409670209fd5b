"""Headless, seeded DQN and TCB-DQN training (``lhd train``).

A run writes ``runs/<name>/``: ``config.json`` (the resolved experiment), ``episodes.csv`` (one
row per episode), ``tb/`` (TensorBoard scalars), ``checkpoints/`` (everything a resumed run needs
to continue identically), ``episodes.jsonl.gz`` (every episode's step log, for replay),
``training.rrd`` (the rerun recording), and at the end ``policy.pt`` (state dict and metadata),
``policy.onnx`` and ``curve.png``. The folder's layout and its crash-safe writing (a run killed at
any moment resumes identically) live in :mod:`lhd_mujoco.recording.runs`.

``workers`` (``ExperimentCfg.workers``): with 1 the learner acts and learns online in this
process (:func:`run_episode`); with W > 1 rounds of W episodes run in worker processes and are
learned from in episode order after each round (:mod:`lhd_mujoco.learning.workers`);
checkpoints then fall at the ends of rounds, so a resumed run continues with the same rounds.
"""

from __future__ import annotations

import contextlib
import dataclasses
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
from lhd_mujoco.config import ExperimentCfg, to_dict
from lhd_mujoco.envs.make import action_names, for_episode, make_env
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.learning.demonstrations import ROUTE_SETS, fill_memory
from lhd_mujoco.learning.dqn import DQNAgent, QNetwork
from lhd_mujoco.learning.workers import EnvSpec, WorkerPool, episode_row, resolve_workers
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import Recorder, recording
from lhd_mujoco.recording.runs import (  # noqa: F401  (Run and CSV_FIELDS: imported from here too)
    CSV_FIELDS,
    Run,
    RunLockedError,
    append_episode_log,
    append_row,
    csv_header,
    resume_point,
    save_checkpoint,
    truncate,
)
from lhd_mujoco.util.atomic import atomic_path, atomic_write_json
from lhd_mujoco.viz.plots import save_curve

#: Per-episode environment seeds: ``SEED_STRIDE * seed + episode``.
SEED_STRIDE = 100_003


class RunExistsError(RuntimeError):
    pass


def episode_seed(cfg: ExperimentCfg, episode: int) -> int:
    return SEED_STRIDE * cfg.seed + episode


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
    lhd = for_episode(env, seed)
    names = action_names(env)
    losses, qs = [], []
    own: list[tuple] = []  # the episode's transitions, for self-imitation

    def on_transition(obs, action, reward, obs2, terminated, info) -> None:
        k = int(info.get("tcb_steps", 1))
        stats = agent.observe(obs, action, reward, obs2, terminated, k)
        if agent.cfg.self_imitation:
            own.append((obs, action, reward, obs2, terminated, k))
        if stats is not None:
            losses.append(stats.loss)
            qs.append(stats.q_mean)

    on_step = None
    if recorder is not None:
        recorder.log_world(lhd)
        recorder.begin_episode(episode)

        def on_step(e, record, q) -> None:
            recorder.log_step(e, record, episode, q, names)

    agent.explorer.new_episode()
    ep = rollout(
        env,
        lambda obs: agent.act(obs, greedy=greedy),
        seed,
        on_transition=on_transition if learn else None,
        on_step=on_step,
    )
    if learn:
        agent.end_episode()
    if learn and ep.success and own:
        agent.imitate(tuple(zip(*own, strict=True)))
    row = episode_row(ep, episode, agent.epsilon, losses, qs)
    log = EpisodeLog.from_episode(
        ep, to_dict(lhd.cfg), episode, success=ep.success, crashed=ep.crashed
    )
    if recorder is not None:
        recorder.end_episode(episode, ep.episode_return)
    return EpisodeResult(row, log)


def _truncate_run(run: Run, last_episode: int) -> None:
    """Drop the rows and logs a run wrote after its last checkpoint (before resuming)."""
    truncate(run, last_episode)


def export_policy(agent: DQNAgent, env, cfg: ExperimentCfg, run: Run) -> None:
    """``policy.pt`` (plain dict: loads with ``weights_only=True``) and ``policy.onnx``.
    ``env``: the environment stack or its :class:`EnvSpec`."""
    spec = env if isinstance(env, EnvSpec) else EnvSpec.of(env)
    meta = {
        "state_dict": agent.q.state_dict(),
        "n_inputs": spec.n_inputs,
        "n_actions": spec.n_actions,
        "hidden": cfg.dqn.hidden,
        "observation_names": spec.observation_names,
        "action_names": spec.action_names,
        "experiment": to_dict(cfg),
    }
    with atomic_path(run.policy) as tmp:
        torch.save(meta, tmp)
    model = agent.q.eval()
    dummy = torch.zeros(1, meta["n_inputs"])
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # the exporter logs about optional torchvision operators
    with atomic_path(run.onnx) as tmp, warnings.catch_warnings():  # torch's exporter internals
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


def load_policy(path: Path) -> tuple[QNetwork, dict[str, Any]]:
    """The greedy Q-network of a finished run and its metadata."""
    meta = torch.load(path, weights_only=True)
    q = QNetwork(meta["n_inputs"], meta["n_actions"], meta["hidden"])
    q.load_state_dict(meta["state_dict"])
    return q.eval(), meta


def _sequential_episodes(env, agent: DQNAgent, cfg: ExperimentCfg, episodes, recorder):
    """``(episode, result, round_end)``: one process acting and learning online (workers = 1,
    the paper's DQN); every episode is a round of its own."""
    for ep in episodes:
        rec = recorder if recorder is not None and ep % cfg.record_every == 0 else None
        yield ep, run_episode(env, agent, cfg, ep, episode_seed(cfg, ep), recorder=rec), True


def _parallel_episodes(pool: WorkerPool, agent: DQNAgent, cfg: ExperimentCfg, episodes, recorder):
    """``(episode, result, round_end)``: rounds of ``cfg.workers`` episodes acted in ``pool``
    with the weights of the round's start, then learned from in episode order (see
    :mod:`lhd_mujoco.learning.workers`)."""
    names = pool.spec.action_names
    pending: list[int] = []
    for ep in episodes:  # consumed a round at a time (the progress bar counts as they finish)
        pending.append(ep)
        if len(pending) < cfg.workers and ep < cfg.episodes - 1:
            continue
        weights, decisions = agent.actor_weights(), agent.decisions
        recorded = [recorder is not None and e % cfg.record_every == 0 for e in pending]
        results = pool.run(
            [
                {
                    "episode": e,
                    "seed": episode_seed(cfg, e),
                    "weights": weights,
                    "decisions": decisions,
                    "record": rec,
                }
                for e, rec in zip(pending, recorded, strict=True)
            ]
        )
        for i, (e, res) in enumerate(zip(pending, results, strict=True)):
            losses, qs = agent.ingest(res["transitions"])
            row = res["row"]
            if row["success"]:
                agent.imitate(res["transitions"])
            row["epsilon"] = agent.epsilon
            row["loss"] = float(np.mean(losses)) if losses else math.nan
            row["q_mean"] = float(np.mean(qs)) if qs else math.nan
            if res["frames"] is not None:
                recorder.log_world_data(pool.world)  # once: the static world
                recorder.begin_episode(e)
                for frame in res["frames"]:
                    recorder.log_frame(frame, names)
                recorder.end_episode(e, row["return"])
            result = EpisodeResult(row, EpisodeLog.from_json(res["log"]))
            yield e, result, i == len(pending) - 1
        pending = []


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
    if resume:
        cfg = run.experiment()
    if cfg.demo_episodes and cfg.env.action_set not in ROUTE_SETS:
        raise ValueError(
            f"{cfg.name}: demo_episodes needs a route action set ({', '.join(ROUTE_SETS)}), "
            f"not {cfg.env.action_set!r}"
        )
    if cfg.dqn.demo_fraction > 0 and not (cfg.demo_episodes or cfg.dqn.self_imitation):
        raise ValueError(
            f"{cfg.name}: dqn.demo_fraction (DQfD) needs demo_episodes > 0 or "
            "dqn.self_imitation > 0"
        )
    if cfg.dqn.self_imitation and cfg.dqn.demo_fraction <= 0:
        raise ValueError(
            f"{cfg.name}: dqn.self_imitation needs dqn.demo_fraction > 0 (the share of every "
            "batch drawn from the episodes it keeps)"
        )
    if cfg.dqn.self_imitation < 0:
        raise ValueError(f"{cfg.name}: dqn.self_imitation must be >= 0 (transitions)")
    if cfg.dqn.demo_fraction > 0 and cfg.dqn.priority > 0:
        raise ValueError(f"{cfg.name}: dqn.demo_fraction and dqn.priority do not go together")
    if not 0 <= cfg.dqn.demo_fraction < 1:
        raise ValueError(f"{cfg.name}: dqn.demo_fraction must be in [0, 1)")
    if cfg.dqn.n_step < 1:
        raise ValueError(f"{cfg.name}: dqn.n_step must be >= 1 (decisions), not {cfg.dqn.n_step}")
    if cfg.dqn.explore_hold != 0 and not (
        cfg.dqn.explore_hold > 1 and cfg.dqn.explore_hold_max >= 1
    ):
        raise ValueError(
            f"{cfg.name}: dqn.explore_hold must be 0 (plain epsilon-greedy) or a zeta exponent "
            f"> 1 with dqn.explore_hold_max >= 1, not {cfg.dqn.explore_hold} and "
            f"{cfg.dqn.explore_hold_max}"
        )
    # the lock is held to the end: a second trainer on this folder is refused; ``procs`` holds
    # the worker processes, if any
    with run.lock(), contextlib.ExitStack() as procs:
        start = 0
        state = None
        if resume:
            state, start = resume_point(run)  # reports the checkpoints it passes over
        elif run.config.exists() and not force:
            raise RunExistsError(f"{run.root}: a run is already there (use --resume or --force)")
        elif force:
            run.clear()
        run.checkpoints.mkdir(exist_ok=True)
        # "every core" is resolved now and saved, so that a resumed run keeps its rounds
        cfg = dataclasses.replace(cfg, workers=resolve_workers(cfg.workers))
        atomic_write_json(run.config, to_dict(cfg))

        torch.set_num_threads(1)
        torch.use_deterministic_algorithms(True)
        mode = record if record is not None else cfg.record
        target = {"file": run.recording, "none": None}.get(mode, mode)
        if start >= cfg.episodes:  # a finished run resumed: nothing left to record
            target = None
        pool = None
        if cfg.workers > 1 and start < cfg.episodes:
            # the environments live in the workers only (a large tunnel is not held twice)
            world_seed = episode_seed(cfg, start) if target is not None else None
            n = min(cfg.workers, cfg.episodes - start)
            pool = procs.enter_context(WorkerPool(cfg, n, world_seed=world_seed))
            env = spec = pool.spec
        else:
            env = make_env(cfg.env, cfg.algorithm)
            spec = EnvSpec.of(env)
        agent = DQNAgent(spec.n_inputs, spec.n_actions, cfg.dqn, cfg.seed, spec.observation_scale)
        if state is not None:
            agent.load_state_dict(state["agent"])
        elif cfg.demo_episodes:
            demo_env = env if pool is None else make_env(cfg.env, cfg.algorithm)
            seeds = [episode_seed(cfg, cfg.episodes + i) for i in range(cfg.demo_episodes)]
            goals, stored = fill_memory(demo_env, agent, seeds)
            if progress:
                print(
                    f"{cfg.name}: {len(seeds)} scripted episodes ({goals} at the goal), "
                    f"{stored} transitions in the "
                    + ("demonstration memory" if agent.demos is not None else "replay memory"),
                    file=sys.stderr,
                )
        writer = SummaryWriter(str(run.tb), purge_step=start if start else None)
        start_decision = 0
        if target == run.recording:
            target = run.recording_part(start)  # earlier parts stay as they are, readable
            for stale in run.recording_parts()[1:]:  # of attempts that began after ``start``
                if int(stale.stem.rsplit("_", 1)[1]) > start:
                    stale.unlink()
            start_decision = sum(
                int(r["length"]) for r in run.rows() if int(r["episode"]) % cfg.record_every == 0
            )
        t_start = time.perf_counter()
        decisions = 0
        with contextlib.ExitStack() as stack:
            recorder = stack.enter_context(
                recording(target, f"{cfg.name}-train", cfg.rerun_url, start_decision=start_decision)
            )
            fcsv = stack.enter_context(run.csv.open("w" if start == 0 else "a", newline=""))
            flogs = stack.enter_context(run.logs.open("wb" if start == 0 else "ab"))
            if start == 0:
                fcsv.write(csv_header())
                fcsv.flush()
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
            if pool is not None:
                episodes = _parallel_episodes(pool, agent, cfg, bar, recorder)
            else:
                episodes = _sequential_episodes(env, agent, cfg, bar, recorder)
            due = False  # a checkpoint falls due inside the current round
            try:
                for ep, result, round_end in episodes:
                    row = result.row
                    append_row(fcsv, row)
                    append_episode_log(flogs, result.log.to_json())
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
                    due = (
                        due
                        or last
                        or bool(cfg.checkpoint_every and (ep + 1) % cfg.checkpoint_every == 0)
                    )
                    if due and round_end:  # a round's workers hold no state: resume from here
                        due = False
                        if recorder is not None:
                            recorder.flush()  # no gap between a killed part and the next
                        for f in (fcsv, flogs):  # on disk before the checkpoint that counts on them
                            f.flush()
                            os.fsync(f.fileno())
                        save_checkpoint(
                            run.checkpoint_path(ep),
                            {"episode": ep, "agent": agent.state_dict(), "config": to_dict(cfg)},
                            save=torch.save,
                        )
            finally:
                bar.close()
                writer.close()
        if pool is not None:
            pool.close()  # before the export: the workers' memory is not needed for it
        export_policy(agent, env, cfg, run)
        save_curve(run.rows(), run.curve, f"{cfg.name} ({cfg.algorithm}, seed {cfg.seed})")
        return run

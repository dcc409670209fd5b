"""Episodes in worker processes for training on every core (``workers`` > 1).

The learner (:func:`lhd_mujoco.learning.train.train`) runs training in synchronous rounds of W
episodes: it sends every worker the Q-network's weights and the decision count of the round's
start; worker ``k`` runs episode ``r * W + k`` of round ``r`` from its usual seed, acting
epsilon-greedily with its own exploration generator (derived from the run's seed and the episode
number, so nothing depends on timing or on which process ran what), and sends back the episode's
transitions, its row, its step log and, when it is recorded, its frames. The learner then stores
and learns from the transitions in episode order, with the same updates the one-process learner
makes per transition. A run is therefore deterministic for its seed and its worker count.

This module does not import torch: a worker needs only the forward pass of the small Q-network,
done here in numpy, which keeps each worker's memory at the simulator's.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import multiprocessing as mp
import os
import pickle
import traceback
from typing import Any

import numpy as np

from lhd_mujoco.config import DQNCfg, ExperimentCfg, from_dict, to_dict
from lhd_mujoco.envs.make import action_names, for_episode, inner, make_env
from lhd_mujoco.envs.rollout import Episode, rollout
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.rerun_stream import capture_frame, capture_world

#: The exploration generator of episode ``e`` of a run with seed ``s``:
#: ``np.random.default_rng([EXPLORE_STREAM, s, e])``.
EXPLORE_STREAM = 0x6C6864


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def resolve_workers(workers: int) -> int:
    """The worker count a setting stands for (0: one per core)."""
    if workers < 0:
        raise ValueError(f"workers must be 0 (every core) or more, not {workers}")
    return workers or available_cores()


@dataclasses.dataclass(frozen=True)
class EnvSpec:
    """What the learner needs of an environment stack it does not build itself (workers > 1:
    the environments live in the workers, and a large tunnel's model is not held twice)."""

    n_inputs: int
    n_actions: int
    observation_scale: np.ndarray
    observation_names: list[str]
    action_names: list[str]

    @classmethod
    def of(cls, env) -> EnvSpec:
        lhd = inner(env)
        return cls(
            int(env.observation_space.shape[0]),
            int(env.action_space.n),
            lhd.observation_scale(),
            lhd.observation_names(),
            action_names(env),
        )


def epsilon_at(cfg: DQNCfg, decisions: int) -> float:
    """The exploration rate after ``decisions`` epsilon-greedy decisions (linear decay)."""
    frac = min(1.0, decisions / max(1, cfg.epsilon_decay))
    return cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)


class Explorer:
    """Epsilon-greedy choice of an action from its Q-values, plain or temporally extended
    (``DQNCfg.explore_hold``: an exploratory action is kept for a drawn number of decisions).
    One per acting agent; :meth:`new_episode` ends a kept action at an episode's start."""

    def __init__(self, cfg: DQNCfg, rng: np.random.Generator) -> None:
        self.cfg, self.rng = cfg, rng
        self.held, self.left = 0, 0

    def new_episode(self) -> None:
        self.left = 0

    def choose(self, q: np.ndarray, epsilon: float) -> int:
        """The action for Q-values ``q`` at exploration rate ``epsilon``. Plain: random with
        probability ``epsilon``, else the greedy one. Extended (ez-greedy, Dabney et al. 2021):
        while an exploratory action is kept it is chosen again without a draw; a new one is
        kept for n decisions, n ~ zeta(``explore_hold``) up to ``explore_hold_max``."""
        if self.left > 0:
            self.left -= 1
            return self.held
        if self.rng.random() >= epsilon:
            return int(np.argmax(q))
        action = int(self.rng.integers(len(q)))
        if self.cfg.explore_hold > 0:
            n = min(int(self.rng.zipf(self.cfg.explore_hold)), self.cfg.explore_hold_max)
            self.held, self.left = action, n - 1
        return action


def episode_row(
    ep: Episode, episode: int, epsilon: float, losses: list[float], qs: list[float]
) -> dict[str, Any]:
    """The CSV row of a finished episode."""
    info = ep.final_info
    return {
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
        "epsilon": epsilon,
        "loss": float(np.mean(losses)) if losses else math.nan,
        "q_mean": float(np.mean(qs)) if qs else math.nan,
        "wall_time": ep.wall_time,
    }


class Actor:
    """The acting half of the DQN agent: epsilon-greedy on a numpy copy of the Q-network."""

    def __init__(
        self, weights: dict[str, np.ndarray], cfg: DQNCfg, decisions: int, seed: int, episode: int
    ) -> None:
        self.inv_scale = weights["inv_scale"]
        self.w1, self.b1 = weights["hidden.weight"], weights["hidden.bias"]
        self.w2, self.b2 = weights["out.weight"], weights["out.bias"]
        self.cfg, self.decisions = cfg, decisions
        self.explorer = Explorer(cfg, np.random.default_rng([EXPLORE_STREAM, seed, episode]))

    def q_values(self, state: np.ndarray) -> np.ndarray:
        x = np.asarray(state, dtype=np.float32) * self.inv_scale
        return np.maximum(x @ self.w1.T + self.b1, 0.0) @ self.w2.T + self.b2

    def __call__(self, state: np.ndarray) -> tuple[int, np.ndarray]:
        q = self.q_values(state)
        action = self.explorer.choose(q, epsilon_at(self.cfg, self.decisions))
        self.decisions += 1
        return action, q


def worker_episode(
    env,
    cfg: ExperimentCfg,
    episode: int,
    seed: int,
    weights: dict[str, np.ndarray],
    decisions: int,
    record: bool,
) -> dict[str, Any]:
    """One training episode acted in a worker; what the learner needs of it."""
    lhd = for_episode(env, seed)
    actor = Actor(weights, cfg.dqn, decisions, cfg.seed, episode)
    s, a, r, s2, done, k = [], [], [], [], [], []
    frames: list[dict] | None = [] if record else None

    def on_transition(obs, action, reward, obs2, terminated, info) -> None:
        s.append(obs)
        a.append(int(action))
        r.append(reward)
        s2.append(obs2)
        done.append(bool(terminated))
        k.append(int(info.get("tcb_steps", 1)))

    def on_step(e, step, q) -> None:
        frames.append(capture_frame(e, step, q))

    ep = rollout(env, actor, seed, on_transition=on_transition, on_step=on_step if record else None)
    log = EpisodeLog.from_episode(
        ep, to_dict(lhd.cfg), episode, success=ep.success, crashed=ep.crashed
    )
    return {
        "row": episode_row(ep, episode, math.nan, [], []),
        "log": log.to_json(),
        "transitions": (s, a, r, s2, done, k),
        "frames": frames,
    }


def _worker_main(conn, cfg_dict: dict[str, Any], world_seed: int | None) -> None:
    """A worker process: build the environment once (and report its :class:`EnvSpec`, and with
    ``world_seed`` the recording's static world), then run the episodes it is sent."""
    try:
        cfg = from_dict(ExperimentCfg, cfg_dict)
        env = make_env(cfg.env, cfg.algorithm)
        world = None
        if world_seed is not None:
            env.reset(seed=world_seed)  # places the (static) tunnel geometry
            world = capture_world(inner(env))
        conn.send(("ready", (EnvSpec.of(env), world)))
        while True:
            try:
                job = conn.recv()
            except EOFError:  # the learner is gone (killed): so are we
                return
            if job is None:
                return
            conn.send(("ok", worker_episode(env, cfg, **job)))
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the learner reports it
        return
    except BaseException as e:
        # a configuration error (a missing scan, a bad scenario) keeps its type, so that the
        # command line reports it in one line as it does without workers
        plain = isinstance(e, (ValueError, OSError))
        with contextlib.suppress(OSError, pickle.PicklingError, TypeError):
            conn.send(("error", (e if plain else None, traceback.format_exc())))


class WorkerError(RuntimeError):
    """A worker process failed (its traceback is the message)."""


class WorkerPool:
    """``n`` worker processes (spawned), each with its own environment; worker ``k`` always gets
    the ``k``-th job of a round. ``spec``: the environments' :class:`EnvSpec`; ``world``: the
    recording's static world (worker 0's, with ``world_seed``), else None."""

    def __init__(self, cfg: ExperimentCfg, n: int, world_seed: int | None = None) -> None:
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        try:
            for k in range(n):
                parent, child = ctx.Pipe()
                proc = ctx.Process(
                    target=_worker_main,
                    args=(child, to_dict(cfg), world_seed if k == 0 else None),
                    name=f"lhd-worker-{k}",
                    daemon=True,
                )
                proc.start()
                child.close()
                self.conns.append(parent)
                self.procs.append(proc)
            self.spec, self.world = self._receive(0)
            for k in range(1, n):
                self._receive(k)
        except BaseException:
            self.close(abort=True)
            raise

    @property
    def size(self) -> int:
        return len(self.conns)

    def _receive(self, k: int) -> Any:
        try:
            status, payload = self.conns[k].recv()
        except EOFError:
            code = self.procs[k].exitcode
            raise WorkerError(f"worker {k} died (exit code {code})") from None
        if status == "error":
            error, trace = payload
            if error is not None:
                raise error
            raise WorkerError(f"worker {k} failed:\n{trace}")
        return payload

    def run(self, jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Run up to ``size`` jobs at once (``worker_episode`` keyword arguments); their results
        in the order of the jobs."""
        if len(jobs) > self.size:
            raise ValueError(f"{len(jobs)} jobs for {self.size} workers")
        for conn, job in zip(self.conns, jobs, strict=False):
            conn.send(job)
        return [self._receive(k) for k in range(len(jobs))]

    def close(self, abort: bool = False) -> None:
        """Stop the workers: ask them to (or, with ``abort``, terminate them mid-episode)."""
        for conn in self.conns:
            with contextlib.suppress(OSError):
                conn.send(None)
        for proc in self.procs:
            proc.join(timeout=0 if abort else 5)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        for conn in self.conns:
            conn.close()
        self.conns, self.procs = [], []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, kind, value, tb) -> None:
        self.close(abort=kind is not None)

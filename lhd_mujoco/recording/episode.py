"""Episode logs: every step's driver, action, commands and outcome, saved as JSON, enough to
re-simulate the episode exactly (``replay``) and to draw or record it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco.config import EnvCfg, from_dict
from lhd_mujoco.envs.history import EpisodeHistory, Listener, StepRecord
from lhd_mujoco.envs.rollout import Episode
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.util.atomic import atomic_write_json

FORMAT = "lhd_mujoco.episode/1"


@dataclasses.dataclass
class EpisodeLog:
    """One episode: the environment config and seed it ran with, and its steps."""

    env_config: dict[str, Any]
    seed: int
    steps: list[StepRecord]
    episode: int = 0
    follower_reward_at_reset: float = 0.0
    outcome: dict[str, Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_episode(
        cls, ep: Episode, env_config: dict[str, Any], episode: int = 0, **outcome: Any
    ) -> EpisodeLog:
        """The log of a rollout (``env_config``: ``to_dict`` of the environment's EnvCfg)."""
        steps = list(ep.steps)
        log = cls(env_config, ep.seed, steps, episode)
        log.outcome = {
            "return": float(sum(s.reward for s in steps)),
            "length": len(steps),
            "agent_steps": sum(s.driver == "agent" for s in steps),
            "follower_steps": sum(s.driver == "follower" for s in steps),
            **outcome,
        }
        return log

    @property
    def actions(self) -> list[int | None]:
        """The agent's action at each agent step (the paper's action tables)."""
        return [s.action for s in self.steps if s.driver == "agent"]

    def path(self) -> np.ndarray:
        """(N, 2) front-axle positions after each step [m]."""
        return np.array([s.front_axle for s in self.steps]).reshape(-1, 2)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "episode": self.episode,
            "seed": self.seed,
            "env_config": self.env_config,
            "outcome": self.outcome,
            "steps": [dataclasses.asdict(s) for s in self.steps],
        }

    def save(self, path: str | Path) -> Path:
        """Write atomically (a temporary file renamed into place)."""
        return atomic_write_json(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> EpisodeLog:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ValueError(f"{path}: no such episode log") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not an episode log ({e})") from None
        if data.get("format") != FORMAT:
            raise ValueError(f"{path}: not an episode log (format {data.get('format')!r})")
        return cls.from_json(data)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeLog:
        steps = [
            StepRecord(
                **{**s, "front_axle": tuple(s["front_axle"]), "rear_axle": tuple(s["rear_axle"])}
            )
            for s in data["steps"]
        ]
        return cls(
            data["env_config"],
            int(data["seed"]),
            steps,
            int(data["episode"]),
            outcome=data.get("outcome", {}),
        )


def replay(
    log: EpisodeLog, env: LhdTunnelEnv | None = None, on_step: Listener | None = None
) -> EpisodeHistory:
    """Re-simulate ``log`` from its commands; returns the history stack at the episode's end
    (``.steps`` the re-simulated records, ``.unwrapped`` the environment).

    The commands (speed and articulation targets) of each step are sent in order through the
    ``command`` action set, so the result does not depend on the policy, the wall-follower or the
    action set that produced them. ``env`` (made with ``action_set="command"``) may be passed to
    watch it, e.g. in the ``human`` render mode.
    """
    if env is None:
        cfg = from_dict(EnvCfg, {**log.env_config, "action_set": "command"}, where="episode")
        env = LhdTunnelEnv(cfg)
    if env.cfg.action_set != "command":
        raise ValueError("replay needs an environment with action_set='command'")
    stack = EpisodeHistory(env)
    if on_step is not None:
        stack.listeners.append(on_step)
    stack.reset(seed=log.seed)
    for step in log.steps:
        stack.step(np.array([step.speed, step.articulation]))
    return stack

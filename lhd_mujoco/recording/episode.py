"""Episode logs: every step's driver, action, commands and outcome, saved as JSON, enough to
re-simulate the episode exactly (``replay``) and to draw or record it."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco.config import EnvCfg, from_dict, to_dict
from lhd_mujoco.machine.drive import DriveCommand
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv, StepRecord

FORMAT = "lhd_mujoco.recording.episode/1"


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
    def from_env(cls, env: LhdTunnelEnv, seed: int, episode: int = 0, **outcome: Any) -> EpisodeLog:
        steps = list(env.history)
        log = cls(to_dict(env.cfg), seed, steps, episode)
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
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(self.to_json(), f)
        os.replace(tmp, path)
        return path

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


def replay(log: EpisodeLog, env: LhdTunnelEnv | None = None, on_step=None) -> LhdTunnelEnv:
    """Re-simulate ``log`` from its commands; returns the environment at the episode's end.

    The commands (speed and articulation targets) of each step are replayed in order, so the
    result does not depend on the policy, the wall-follower or the action set that produced them.
    """
    if env is None:
        env = LhdTunnelEnv(from_dict(EnvCfg, log.env_config, where="episode env_config"))
    env.reset(seed=log.seed)
    for step in log.steps:
        env.step_command(
            DriveCommand(speed=step.speed, articulation=step.articulation),
            driver=step.driver,
            action=step.action,
        )
        if on_step is not None:
            on_step(env)
    return env

"""The step history of an episode as a gymnasium wrapper: every environment step (the agent's
and the wall-follower's alike) as a :class:`StepRecord`, built from the step's ``info``.

Place it directly around :class:`~lhd_mujoco.envs.tunnel_env.LhdTunnelEnv` (inside the TCB
hand-over, which takes several environment steps per agent decision); listeners are told of each
step as it happens, while the simulation is in that state (a recorder reads the machine's pose).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.rewards import TERMS


@dataclasses.dataclass
class StepRecord:
    """One environment step as a recording or a replay needs it."""

    driver: str  # "agent" or "follower"
    action: int | list[float] | None  # the agent's action, None for the follower
    speed: float  # commanded speed target [m/s]
    articulation: float  # commanded articulation target [rad]
    reward: float
    terms: dict[str, float]
    front_axle: tuple[float, float]
    rear_axle: tuple[float, float]
    heading_front: float
    heading_rear: float
    articulation_measured: float
    speed_measured: float
    time: float

    @classmethod
    def from_step(cls, reward: float, info: dict[str, Any]) -> StepRecord:
        speed, gamma = info["command"]
        return cls(
            driver=info["driver"],
            action=info["action"],
            speed=float(speed),
            articulation=float(gamma),
            reward=float(reward),
            terms={t: float(info[f"reward_{t}"]) for t in TERMS},
            front_axle=tuple(float(v) for v in info["front_axle"]),
            rear_axle=tuple(float(v) for v in info["rear_axle"]),
            heading_front=float(info["heading_front"]),
            heading_rear=float(info["heading_rear"]),
            articulation_measured=float(info["articulation"]),
            speed_measured=float(info["speed"]),
            time=float(info["time"]),
        )


#: ``listener(env, record)`` after each step; ``env`` is the unwrapped environment.
Listener = Callable[[Any, StepRecord], None]


class EpisodeHistory(gym.Wrapper):
    """Keeps this episode's :class:`StepRecord` list in ``steps``; ``listeners`` are called
    after every step."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps: list[StepRecord] = []
        self.listeners: list[Listener] = []

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self.steps = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        record = StepRecord.from_step(reward, info)
        self.steps.append(record)
        for listener in self.listeners:
            listener(self.env.unwrapped, record)
        return obs, reward, terminated, truncated, info


def history_of(env: gym.Env) -> EpisodeHistory:
    """The :class:`EpisodeHistory` in an environment stack (through wrappers and
    :class:`~lhd_mujoco.envs.tcb.TcbEnv`)."""
    e: Any = env
    while e is not None:
        if isinstance(e, EpisodeHistory):
            return e
        held = getattr(e, "history", None)
        if isinstance(held, EpisodeHistory):
            return held
        e = getattr(e, "env", None)
    raise TypeError(
        f"{env}: no EpisodeHistory in this environment stack "
        "(build it with lhd_mujoco.envs.make.make_env or wrap the LhdTunnelEnv in EpisodeHistory)"
    )

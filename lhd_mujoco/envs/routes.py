"""Many routes, one environment: :class:`RouteMix` trains (and evaluates) a policy on several
scenarios (``EnvCfg.routes``), drawing one for each episode.

Routes of the same tunnel share one environment stack (one compiled scene; the route is
switched with :meth:`~lhd_mujoco.envs.tunnel_env.LhdTunnelEnv.use_scenario`); each tunnel's
stack is built the first time one of its routes is drawn. The draw is a function of the
episode's seed (:meth:`RouteMix.prepare`), so the same seed gives the same route and the same
trajectory, and a run is the same however its episodes are scheduled. Every route must give
the same observations (names and order) and actions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from lhd_mujoco.config import EnvCfg, ScenarioCfg
from lhd_mujoco.envs.history import EpisodeHistory, history_of
from lhd_mujoco.envs.scenario import Scenario, resolve_scenario
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

Step = tuple[np.ndarray, float, bool, bool, dict[str, Any]]


def _lhd_of(stack: gym.Env) -> LhdTunnelEnv:
    """The LhdTunnelEnv of a plain or TCB stack (the TCB stack holds it as ``.lhd``)."""
    base = stack.unwrapped
    return getattr(base, "lhd", base)


#: ``EnvCfg.route_draw`` values.
DRAWS = ("random", "cycle")


def route_index(seed: int | None, n: int, rng: np.random.Generator, draw: str = "random") -> int:
    """Which of ``n`` routes an episode reset with ``seed`` drives (``rng`` when None)."""
    if seed is None:
        return int(rng.integers(n))
    if draw == "cycle":
        return seed % n
    return int(np.random.default_rng([seed, 0x524F55]).integers(n))


class RouteMix(gym.Env):
    """See the module docstring. ``build(env_cfg)`` makes one environment stack (the
    algorithm's: :func:`lhd_mujoco.envs.make.make_env` without routes)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvCfg, build: Callable[[EnvCfg], gym.Env]) -> None:
        super().__init__()
        if not config.routes:
            raise ValueError("env.routes: a route mix needs at least one scenario")
        if config.route_draw not in DRAWS:
            raise ValueError(f"env.route_draw: {config.route_draw!r} is not one of {DRAWS}")
        self.cfg = config
        self.routes: list[ScenarioCfg] = list(config.routes)
        self._build = build
        self._resolved: dict[int, Scenario] = {}
        self._stacks: dict[str, gym.Env] = {}
        self.index = -1
        self.stack = self._activate(0)
        self.action_space = self.stack.action_space
        self.observation_space = self.stack.observation_space
        self._names = self.lhd.observation_names()

    # --- the current route ----------------------------------------------------------------
    @property
    def lhd(self) -> LhdTunnelEnv:
        """The current route's :class:`~lhd_mujoco.envs.tunnel_env.LhdTunnelEnv`."""
        return _lhd_of(self.stack)

    @property
    def history(self) -> EpisodeHistory:
        """The current route's step history."""
        return history_of(self.stack)

    @property
    def route_name(self) -> str:
        cfg = self.routes[self.index]
        return cfg.description or f"route {self.index}"

    def prepare(self, seed: int | None) -> None:
        """Make the route an episode reset with ``seed`` drives the current one (``reset``
        does this itself; the rollout calls it first so that the stack it reads is that
        episode's)."""
        self._activate(route_index(seed, len(self.routes), self.np_random, self.cfg.route_draw))

    def _activate(self, i: int) -> gym.Env:
        if i == self.index:
            return self.stack
        cfg = self.routes[i]
        if i not in self._resolved:
            self._resolved[i] = resolve_scenario(cfg)
        scenario = self._resolved[i]
        stack = self._stacks.get(cfg.tunnel)
        if stack is None:
            stack = self._build(dataclasses.replace(self.cfg, scenario=cfg, routes=()))
            self._stacks[cfg.tunnel] = stack
        lhd = _lhd_of(stack)
        if lhd.scenario is not scenario:
            lhd.use_scenario(scenario)
        if self.index >= 0 and lhd.observation_names() != self._names:
            raise ValueError(
                f"env.routes[{i}] ({cfg.description}): observations {lhd.observation_names()} "
                f"differ from the first route's {self._names}"
            )
        self.index, self.stack = i, stack
        return stack

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.prepare(seed)
        obs, info = self.stack.reset(seed=seed, options=options)
        info["route"] = self.index
        return obs, info

    def step(self, action: int) -> Step:
        obs, reward, terminated, truncated, info = self.stack.step(action)
        info["route"] = self.index
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return self.stack.render()

    def close(self) -> None:
        for stack in self._stacks.values():
            stack.close()

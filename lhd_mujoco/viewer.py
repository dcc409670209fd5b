"""The MuJoCo viewer for people: ``lhd drive`` (a person drives the LHD with the keyboard, the
paper's manual baseline, one of the paper's discrete actions per key press, and the episode is
saved like any other in ``runs/<name>/episodes/``) and ``lhd replay --mujoco`` (a recorded
episode re-simulated from its commands). Both open on the machine's chase camera, behind it in
the tunnel, through the environment's ``human`` render mode.

Keys: arrow up = forward, arrow down = backward, arrow left / right = steer (one decision
each); space = hold (rich action set); backspace = restart the episode; escape closes the viewer.
"""

from __future__ import annotations

import collections
import time
from pathlib import Path

from lhd_mujoco.config import EnvCfg, from_dict, to_dict
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.rollout import Episode
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.drive import Action
from lhd_mujoco.recording.episode import EpisodeLog, replay
from lhd_mujoco.recording.playback import find_episode

# GLFW key codes, as MuJoCo's viewer passes them to key callbacks
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP = 262, 263, 264, 265
KEY_SPACE, KEY_BACKSPACE = 32, 259

#: What each key asks for, as the paper's action names.
KEY_ACTIONS: dict[int, Action | None] = {
    KEY_UP: Action.FORWARD,
    KEY_DOWN: Action.BACKWARD,
    KEY_LEFT: Action.LEFT,
    KEY_RIGHT: Action.RIGHT,
    KEY_SPACE: None,
}
#: In the TCB set, left/right mean increase/decrease the articulation (left = increase here).
TCB_EQUIVALENT = {Action.LEFT: Action.INCREASE, Action.RIGHT: Action.DECREASE}


class KeyboardDriver:
    """Turns key presses into the environment's action indices, one decision per press."""

    def __init__(self, env: LhdTunnelEnv) -> None:
        self.env = env
        self.queue: collections.deque[int] = collections.deque()
        self.restart = False

    def action_index(self, key: int) -> int | None:
        """The action index ``key`` stands for in this environment's action set, if any."""
        if key not in KEY_ACTIONS:
            return None
        wanted = KEY_ACTIONS[key]
        if self.env.cfg.action_set == "tcb":
            wanted = TCB_EQUIVALENT.get(wanted)  # forward, backward and hold have no TCB action
        actions = self.env.actions
        return actions.index(wanted) if wanted in actions else None

    def key(self, keycode: int) -> None:
        """The viewer's key callback."""
        if keycode == KEY_BACKSPACE:
            self.restart = True
            return
        index = self.action_index(keycode)
        if index is not None:
            self.queue.append(index)


def drive(env: LhdTunnelEnv, out_dir: Path, seed: int = 0) -> list[Path]:
    """Open the viewer and let a person drive episodes; returns the saved episode files.
    ``env`` is made with ``render_mode="human"``."""
    driver = KeyboardDriver(env)
    env.viewer_key_callback = driver.key
    stack = EpisodeHistory(env)
    saved: list[Path] = []
    episode = 0
    stack.reset(seed=seed)
    while env.viewer_running():
        if driver.restart:
            driver.restart, driver.queue = False, collections.deque()
            episode += 1
            stack.reset(seed=seed + episode)
        if not driver.queue:
            time.sleep(0.02)
            env.render()
            continue
        _, _, term, trunc, info = stack.step(driver.queue.popleft())
        if term or trunc:
            ep = Episode(seed + episode, list(stack.steps), info, float(env.data.time), 0.0, 0.0)
            log = EpisodeLog.from_episode(
                ep,
                to_dict(env.cfg),
                episode,
                success=ep.success,
                crashed=ep.crashed,
                driver="manual",
            )
            saved.append(log.save(out_dir / "episodes" / f"episode_{episode:05d}.json"))
            print(
                f"episode {episode}: return {log.outcome['return']:.1f}, "
                f"{'goal' if ep.success else 'crash' if ep.crashed else 'end'}; saved {saved[-1]}"
            )
            episode += 1
            driver.queue.clear()
            stack.reset(seed=seed + episode)
    env.close()
    return saved


def replay_in_viewer(
    run_dir: Path, episode: int, eval_episodes: bool = False, realtime: float = 1.0
) -> None:
    """Re-simulate a run's episode in the MuJoCo viewer at ``realtime`` x speed."""
    log = find_episode(run_dir, episode, eval_episodes)
    cfg = from_dict(EnvCfg, {**log.env_config, "action_set": "command"}, where="episode")
    env = LhdTunnelEnv(cfg, render_mode="human", realtime=realtime)
    replay(log, env)
    print(f"episode {episode}: {len(log.steps)} steps re-simulated; close the viewer to exit")
    while env.viewer_running():
        env.render()
        time.sleep(0.05)
    env.close()

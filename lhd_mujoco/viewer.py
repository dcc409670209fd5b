"""``lhd drive``: a person drives the LHD with the keyboard in the MuJoCo viewer (the paper's
manual baseline), one of the paper's discrete actions per key press, and the episode is saved like
any other (``runs/<name>/episodes/``).

Keys: arrow up = forward, arrow down = backward, arrow left / right = steer (one decision
each); space = hold (rich action set); backspace = restart the episode; escape closes the viewer.
"""

from __future__ import annotations

import collections
import time
from pathlib import Path

from lhd_mujoco.machine.drive import Action
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.recording.episode import EpisodeLog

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


def drive(env: LhdTunnelEnv, out_dir: Path, seed: int = 0, realtime: bool = True) -> list[Path]:
    """Open the viewer and let a person drive episodes; returns the saved episode files."""
    import mujoco.viewer

    driver = KeyboardDriver(env)
    saved: list[Path] = []
    episode = 0
    env.reset(seed=seed)
    with mujoco.viewer.launch_passive(env.model, env.data, key_callback=driver.key) as viewer:

        def show() -> None:
            viewer.sync()
            if realtime:
                time.sleep(env.cfg.crash_check_dt)

        env.on_chunk = show
        viewer.sync()
        while viewer.is_running():
            if driver.restart:
                driver.restart, driver.queue = False, collections.deque()
                episode += 1
                env.reset(seed=seed + episode)
                viewer.sync()
            if not driver.queue:
                time.sleep(0.02)
                viewer.sync()
                continue
            _, _, term, trunc, info = env.step(driver.queue.popleft())
            if term or trunc:
                log = EpisodeLog.from_env(
                    env,
                    seed + episode,
                    episode,
                    success=bool(info["goal_reached"]),
                    crashed=bool(info["crashed"]),
                    driver="manual",
                )
                saved.append(log.save(out_dir / "episodes" / f"episode_{episode:05d}.json"))
                print(
                    f"episode {episode}: return {log.outcome['return']:.1f}, "
                    f"{'goal' if info['goal_reached'] else 'crash' if info['crashed'] else 'end'}; "
                    f"saved {saved[-1]}"
                )
                episode += 1
                driver.queue.clear()
                env.reset(seed=seed + episode)
    return saved

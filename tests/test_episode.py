"""Episode logs round-trip through JSON and re-simulate exactly; the keyboard driver maps keys
to the paper's actions."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from lhd_mujoco.config import to_dict
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.envs.scenario import scenario_config
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.drive import Action
from lhd_mujoco.recording.episode import EpisodeLog, replay
from lhd_mujoco.viewer import KEY_DOWN, KEY_LEFT, KEY_RIGHT, KEY_SPACE, KEY_UP, KeyboardDriver

T_JUNCTION = scenario_config("procedural_t_junction")


def _tcb_episode(seed: int = 3) -> tuple[TcbEnv, EpisodeLog]:
    env = TcbEnv(scenario=T_JUNCTION, start_noise=0.3, start_yaw_noise=2.0)
    actions = itertools.cycle([0, 0, 1, 0])
    ep = rollout(env, lambda obs: (next(actions), None), seed)
    return env, EpisodeLog.from_episode(ep, to_dict(env.lhd.cfg), episode=7, success=ep.success)


def test_log_round_trips_through_json(tmp_path) -> None:
    env, log = _tcb_episode()
    path = log.save(tmp_path / "runs" / "ep.json")
    back = EpisodeLog.load(path)
    assert json.dumps(back.to_json()) == json.dumps(log.to_json())
    assert back.episode == 7 and back.seed == 3
    assert back.actions == [s.action for s in env.history.steps if s.driver == "agent"]
    assert {s.driver for s in back.steps} == {"agent", "follower"}
    assert back.outcome["length"] == len(env.history.steps)
    assert not list(tmp_path.rglob(".*"))  # written atomically, nothing left behind


def test_replay_re_simulates_the_episode_exactly(tmp_path) -> None:
    env, log = _tcb_episode()
    replayed = replay(EpisodeLog.load(log.save(tmp_path / "ep.json")))
    np.testing.assert_array_equal(replayed.unwrapped.data.qpos, env.lhd.data.qpos)
    assert [s.front_axle for s in replayed.steps] == [s.front_axle for s in log.steps]
    assert [s.reward for s in replayed.steps] == [s.reward for s in log.steps]


def test_bad_logs_are_clear_errors(tmp_path) -> None:
    with pytest.raises(ValueError, match="no such episode log"):
        EpisodeLog.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json: not an episode log"):
        EpisodeLog.load(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="format"):
        EpisodeLog.load(bad)


def test_keyboard_driver_maps_keys_to_the_action_set() -> None:
    dqn = KeyboardDriver(LhdTunnelEnv(scenario=T_JUNCTION, action_set="dqn"))
    for key in (KEY_UP, KEY_UP, KEY_LEFT, KEY_DOWN, KEY_RIGHT, KEY_SPACE):
        dqn.key(key)
    names = [dqn.env.actions[i] for i in dqn.queue]
    assert names == [Action.FORWARD, Action.FORWARD, Action.LEFT, Action.BACKWARD, Action.RIGHT]
    tcb = KeyboardDriver(LhdTunnelEnv(scenario=T_JUNCTION, action_set="tcb"))
    for key in (KEY_LEFT, KEY_UP, KEY_RIGHT):
        tcb.key(key)
    assert [tcb.env.actions[i] for i in tcb.queue] == [Action.INCREASE, Action.DECREASE]
    rich = KeyboardDriver(LhdTunnelEnv(scenario=T_JUNCTION, action_set="rich"))
    rich.key(KEY_SPACE)
    assert [rich.env.actions[i] for i in rich.queue] == [None]

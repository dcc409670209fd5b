"""The gymnasium environment: spaces, conformance, rewards as named terms, termination,
determinism, the wall-follower and the TCB hand-over (on the procedural box tunnels)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lhd_mujoco
from lhd_mujoco.config import PointRef
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.rewards import TERMS, reward_config
from lhd_mujoco.envs.rollout import follower_policy, rollout
from lhd_mujoco.envs.scenario import scenario_config
from lhd_mujoco.envs.tcb import TcbEnv, TcbWrapper
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

T_JUNCTION = scenario_config("procedural_t_junction")
STRAIGHT = scenario_config("procedural_straight")


def make(scenario=T_JUNCTION, **kw) -> LhdTunnelEnv:
    return LhdTunnelEnv(scenario=scenario, **kw)


def test_gym_make_and_spaces() -> None:
    env = gym.make(lhd_mujoco.ENV_ID, scenario=STRAIGHT, action_set="dqn")
    assert env.action_space == gym.spaces.Discrete(4)
    assert env.observation_space.shape == (4,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs[2] == pytest.approx(0.0, abs=0.05)  # distance from the start
    assert obs[3] == pytest.approx(41.0, abs=0.1)  # distance to the goal: 50 - 9
    env.close()
    tcb = make(action_set="tcb")
    assert tcb.action_space == gym.spaces.Discrete(2)
    assert tcb.observation_names() == [
        "speed",
        "articulation",
        "d_left",
        "d_right",
        "distance_to_goal",
    ]
    mid = make(
        action_set="tcb", scenario=dataclasses.replace(T_JUNCTION, mid=PointRef(xy=(30.0, 0.0)))
    )
    assert "distance_to_mid" in mid.observation_names() and mid.observation_space.shape == (6,)
    rich = make(action_set="rich")
    assert rich.action_space == gym.spaces.Discrete(5)
    assert rich.observation_space.shape == (len(rich.observation_names()),)
    assert rich.observation_space.shape[0] == 8 + rich.radar.n_rays


def test_an_action_outside_the_space_is_refused() -> None:
    """A discrete action out of range (as a Python int, a NumPy integer, a float) is an error
    naming the space; the ends of the range are actions."""
    env = make()
    env.reset(seed=0)
    n = env.action_space.n
    for bad in (n, -1, np.int64(n), 0.5):
        with pytest.raises(ValueError, match=r"is not in Discrete"):
            env.step(bad)
    for good in (0, np.int64(n - 1)):
        env.step(good)
    env.close()


def test_tcb_hold_drives_on_with_the_articulation_as_it_is() -> None:
    env = make(action_set="tcb_hold")
    assert env.action_names() == ["decrease", "increase", "hold"]
    assert env.observation_names() == make(action_set="tcb").observation_names()
    env.reset(seed=0)
    env.step(1)  # increase: turn left
    gamma = env.handles.articulation_command(env.data)
    _, _, _, _, info = env.step(2)
    assert info["command"] == pytest.approx((env.cfg.lhd.max_speed, gamma))
    assert math.degrees(gamma) == pytest.approx(20.0, abs=0.5)


def test_gymnasium_check_env_passes_with_warnings_as_errors() -> None:
    tcb = TcbEnv(scenario=T_JUNCTION)
    for env in (make(action_set="dqn"), make(action_set="tcb"), tcb, make(action_set="rich")):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, skip_render_check=True)


def test_stable_baselines3_check_env_passes() -> None:
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_env_checker.check_env(make(action_set="dqn"), warn=True)
        sb3_env_checker.check_env(TcbEnv(scenario=T_JUNCTION), warn=True)


def _episode(env, seed: int, policy) -> tuple[np.ndarray, list[float]]:
    obs, _ = env.reset(seed=seed)
    trace, rewards = [obs], []
    for t in range(40):
        obs, r, term, trunc, _ = env.step(policy(t))
        trace.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(trace), rewards


def test_same_seed_same_episode_and_seeds_matter() -> None:
    env = make(action_set="dqn", start_noise=0.4, start_yaw_noise=3.0)
    policy = lambda t: [0, 0, 2, 0, 3, 0, 1][t % 7]  # noqa: E731
    a, ra = _episode(env, 11, policy)
    b, rb = _episode(make(action_set="dqn", start_noise=0.4, start_yaw_noise=3.0), 11, policy)
    c, _ = _episode(env, 12, policy)
    assert a.tobytes() == b.tobytes() and ra == rb
    assert not np.array_equal(a[0], c[0])


@pytest.mark.parametrize("equation", ["eq7", "eq8", "eq9", "eq10"])
def test_reward_is_the_sum_of_named_terms(equation: str) -> None:
    env = EpisodeHistory(make(action_set="dqn", reward=reward_config(equation)))
    env.reset(seed=0)
    seen_nonzero = set()
    for t in range(30):
        _, r, term, trunc, info = env.step([0, 0, 3, 0, 2][t % 5])
        terms = {k: info[f"reward_{k}"] for k in TERMS}
        assert r == pytest.approx(sum(terms.values()))
        assert env.steps[-1].terms == terms and env.steps[-1].reward == r
        seen_nonzero |= {k for k, v in terms.items() if v}
        if term or trunc:
            break
    assert "step" in seen_nonzero


def test_eq8_progress_terms_follow_the_distances() -> None:
    env = make(action_set="dqn", reward=reward_config("eq8"))
    obs, _ = env.reset(seed=0)
    for _ in range(4):
        new, r, *_, info = env.step(0)  # forward
        assert info["reward_step"] == -20.0
        assert info["reward_start_progress"] == pytest.approx(20 * (new[2] - obs[2]), abs=1e-3)
        assert info["reward_goal_progress"] == pytest.approx(5 * (obs[3] - new[3]), abs=1e-3)
        assert info["reward_clearance"] == 15.0  # centred in a 5 m drift: 2.5 m > 1.7 m
        obs = new
    assert obs[2] > 2.0  # it drove away from the start


def test_goal_terminates_with_the_goal_reward() -> None:
    env = make(action_set="dqn", scenario=STRAIGHT, reward=reward_config("eq7"))
    env.reset(seed=0)
    for _ in range(60):
        obs, r, term, trunc, info = env.step(0)
        if term or trunc:
            break
    assert term and info["goal_reached"] and not info["crashed"]
    assert info["reward_goal"] == 20.0
    assert obs[3] < 3.0


def test_crash_terminates_or_not_as_configured() -> None:
    for terminate in (True, False):
        env = make(action_set="dqn", terminate_on_crash=terminate, reward=reward_config("eq7"))
        env.reset(seed=0)
        crashed_at = None
        for t in range(25):  # full lock left, then forward into the wall
            _, r, term, trunc, info = env.step(2 if t < 2 else 0)
            if info["crashed"] and crashed_at is None:
                crashed_at = t
                assert info["reward_crash"] == -10.0
                assert term == terminate
                if terminate:
                    break
        assert crashed_at is not None


def test_truncated_at_the_step_limit() -> None:
    scenario = dataclasses.replace(STRAIGHT, max_steps=5)
    env = make(action_set="dqn", scenario=scenario)
    env.reset(seed=0)
    outcomes = [env.step(2 + t % 2)[2:4] for t in range(5)]  # steer at rest: never the goal
    assert outcomes[:4] == [(False, False)] * 4
    assert outcomes[4] == (False, True)


def test_instability_ends_the_episode_and_is_reported() -> None:
    env = make(action_set="dqn")
    env.reset(seed=0)
    env.data.qacc_warmstart[:] = 0
    env.data.qvel[0] = np.nan
    _, _, term, _, info = env.step(0)
    assert info["unstable"] and term


def test_wall_follower_drives_the_whole_straight_drift_without_touching_a_wall() -> None:
    for seed in range(3):
        env = EpisodeHistory(
            make(
                action_set="tcb",
                scenario=STRAIGHT,
                start_noise=0.5,
                start_yaw_noise=4.0,
                follower_action=True,
            )
        )
        ep = rollout(env, follower_policy(env), seed)
        assert not ep.crashed and ep.success
        assert {s.driver for s in ep.steps} == {"follower"}
        assert max(abs(math.degrees(s.articulation)) for s in ep.steps) <= 10.5


def test_tcb_hands_over_at_the_junction_and_sums_rewards() -> None:
    history = EpisodeHistory(make(action_set="tcb", follower_action=True))
    env = TcbWrapper(history)
    assert env.action_space == gym.spaces.Discrete(2)  # the follower's action is not the agent's
    obs, info = env.reset(seed=0)
    lhd = env.unwrapped
    assert info["follower_steps"] > 10  # the follower drove the stem
    assert not lhd.reading.straight_pattern  # ...and handed over at the junction
    assert lhd.front_axle()[0] > 30.0
    n_before = len(history.steps)
    obs, reward, term, trunc, info = env.step(0)
    new = history.steps[n_before:]
    assert info["tcb_steps"] == len(new) == len(info["drivers"])
    assert info["drivers"][0] == "agent" and set(info["drivers"][1:]) <= {"follower"}
    assert reward == pytest.approx(sum(s.reward for s in new))
    assert [s.driver for s in new] == info["drivers"]


def test_tcb_env_is_registered() -> None:
    env = gym.make(lhd_mujoco.TCB_ENV_ID, scenario=T_JUNCTION)
    obs, info = env.reset(seed=0)
    assert env.action_space == gym.spaces.Discrete(2) and "tcb_steps" in info


def test_a_start_that_touches_the_tunnel_fails_at_reset_naming_the_point() -> None:
    """The machine placed against the drift's wall: reset refuses, naming where and how deep;
    the same scenario started on the centre line resets fine."""
    start = dataclasses.replace(STRAIGHT.start, xy=(STRAIGHT.start.xy[0], 2.2))
    env = make(scenario=dataclasses.replace(STRAIGHT, start=start))
    with pytest.raises(ValueError, match=r"touches the tunnel .*overlap by \d+ cm") as err:
        env.reset(seed=0)
    assert "y=2.20 m" in str(err.value) and "wall_" in str(err.value)
    make(scenario=STRAIGHT).reset(seed=0)


def test_start_noise_redraws_until_the_machine_stands_clear() -> None:
    """A start noise wide enough to put the machine into the 5 m drift's wall on some draws:
    reset draws again (from the environment's generator, so seeded) until the start is clear;
    a start in the wall fails after ``START_DRAWS`` draws, saying so."""
    from lhd_mujoco.envs.tunnel_env import START_DRAWS

    env = make(scenario=STRAIGHT, start_noise=1.3)
    ys = []
    for seed in range(12):
        env.reset(seed=seed)
        assert not env.start_clearance().touching
        ys.append(float(env.data.qpos[env.handles.root_qpos + 1]))
    again = make(scenario=STRAIGHT, start_noise=1.3)
    again.reset(seed=5)
    assert float(again.data.qpos[again.handles.root_qpos + 1]) == ys[5]
    # the 2.62 m machine in a 5 m drift has 1.19 m each side: some first draws of +-1.3 m
    # touched (the environment's generator is gymnasium's, seeded at reset)
    first = [
        gym.utils.seeding.np_random(seed)[0].uniform(-1.3, 1.3, size=2)[1] for seed in range(12)
    ]
    assert max(abs(y) for y in first) > 2.5 - 2.62 / 2
    assert max(abs(y) for y in ys) < 2.5 - 2.62 / 2
    start = dataclasses.replace(STRAIGHT.start, xy=(STRAIGHT.start.xy[0], 2.2))  # in the wall
    stuck = make(scenario=dataclasses.replace(STRAIGHT, start=start), start_noise=0.05)
    with pytest.raises(ValueError, match=f"{START_DRAWS - 1} other draws of the start noise"):
        stuck.reset(seed=0)

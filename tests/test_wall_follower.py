"""The wall-follower's ``centre`` steering: its law on hand-made radar readings (walls turned,
a thing ahead on one side, an opening, a wall far ahead) and driving the straight drift."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco.config import WallFollowerCfg
from lhd_mujoco.control.wall_follow import WallFollower
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.rollout import follower_policy, rollout
from lhd_mujoco.envs.scenario import scenario_config
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.presets import machine
from lhd_mujoco.machine.radar import RadarReading

SIDE_X = 1.7  # the side fans' origin ahead of the hinge [m]
FRONT_X = 3.1  # the front fan's origin [m]
CENTRE = WallFollower(WallFollowerCfg(steering="centre"))


def _wall(y: float, angle_deg: float = 0.0, n: int = 9) -> np.ndarray:
    """A side fan's hits on a straight wall ``y`` [m] off the hinge, turned by the angle."""
    x = SIDE_X + np.linspace(-0.9, 0.9, n)
    return np.column_stack([x, y + (x - SIDE_X) * math.tan(math.radians(angle_deg))])


def _reading(left, right, front=()) -> RadarReading:
    front = np.asarray(front, dtype=float).reshape(-1, 2)
    pts = {
        C.RADAR_LEFT: np.asarray(left, dtype=float).reshape(-1, 2),
        C.RADAR_RIGHT: np.asarray(right, dtype=float).reshape(-1, 2),
        C.RADAR_FRONT: np.vstack([front, np.full((9 - len(front), 2), np.nan)]),
    }
    dist = {k: np.where(np.isfinite(p[:, 0]), 1.0, np.nan) for k, p in pts.items()}
    return RadarReading(
        dist=dist,
        front_detected=len(front) > 0,
        left_detected=bool(np.isfinite(pts[C.RADAR_LEFT][:, 0]).any()),
        right_detected=bool(np.isfinite(pts[C.RADAR_RIGHT][:, 0]).any()),
        d_front=8.0,
        d_left=4.0,
        d_right=4.0,
        points=pts,
        origins={
            C.RADAR_FRONT: np.array([FRONT_X, 0.0]),
            **dict.fromkeys(C.RADARS[1:], np.zeros(2)),
        },
    )


def _steer(reading: RadarReading) -> float:
    return math.degrees(CENTRE.command(reading, 0.0).articulation)


def test_centred_between_parallel_walls_it_drives_straight_on() -> None:
    assert _steer(_reading(_wall(2.5), _wall(-2.5))) == pytest.approx(0.0, abs=1e-6)


def test_it_turns_with_the_walls() -> None:
    """Walls turned 6 deg to the left of the machine: it steers left by the aligning share."""
    steer = _steer(_reading(_wall(2.5, 6.0), _wall(-2.5, 6.0)))
    assert steer == pytest.approx(CENTRE.cfg.centre_align * 6.0, abs=0.05)
    assert _steer(_reading(_wall(2.5, -6.0), _wall(-2.5, -6.0))) == pytest.approx(-steer)


def test_it_moves_away_from_a_near_wall_and_from_a_thing_ahead() -> None:
    cfg = CENTRE.cfg
    near_left = _steer(_reading(_wall(1.0), _wall(-2.5)))
    expected = math.degrees(math.atan(cfg.centre_gain * 0.5 * (1.0 - cfg.centre_room) / cfg.speed))
    assert near_left == pytest.approx(expected, abs=1e-6) and near_left < -5.0
    # a post 3 m ahead of the front fan, 0.5 m left of the centre line: steer right, harder
    # the nearer it is
    post_far = _steer(_reading(_wall(2.5), _wall(-2.5), [[FRONT_X + 3.0, 0.5]]))
    post_near = _steer(_reading(_wall(2.5), _wall(-2.5), [[FRONT_X + 1.0, 0.5]]))
    assert post_near < post_far < 0.0
    assert _steer(_reading(_wall(2.5), _wall(-2.5), [[FRONT_X + 1.0, -0.5]])) == -post_near


def test_an_opening_or_a_wall_far_ahead_does_not_pull_it_over() -> None:
    """A side drift on the left (its fan sees nothing): no steer into it; a wall straight
    ahead 8 m off (a bend): hardly any steer."""
    assert _steer(_reading(np.full((9, 2), np.nan), _wall(-2.5))) == pytest.approx(0.0, abs=1e-6)
    ahead = [[FRONT_X + 8.0, y] for y in (-0.3, 0.2)]
    assert abs(_steer(_reading(_wall(2.5), _wall(-2.5), ahead))) < 3.0


def test_unknown_steering_is_refused() -> None:
    with pytest.raises(ValueError, match=r"follower\.steering"):
        WallFollower(WallFollowerCfg(steering="pid"))


def test_centre_steering_drives_the_straight_drift_and_keeps_to_its_middle() -> None:
    """The 3-t class from noisy starts: no contact, at the goal, the front axle within
    0.8 m of the centre line once past the first 10 m (both sides safe there, it keeps
    aligned with the walls)."""
    for seed in range(3):
        env = EpisodeHistory(
            LhdTunnelEnv(
                scenario=scenario_config("procedural_straight"),
                lhd=machine("lhd_3t"),
                start_noise=0.5,
                start_yaw_noise=4.0,
                follower_action=True,
                follower={"steering": "centre"},
            )
        )
        ep = rollout(env, follower_policy(env), seed)
        assert not ep.crashed and ep.success, seed
        past = [s for s in ep.steps if s.front_axle[0] > 20.0]
        assert past and max(abs(s.front_axle[1]) for s in past) < 0.8, seed
        assert max(abs(math.degrees(s.articulation)) for s in ep.steps) <= 25.0 + 0.5


def test_route_handover_looks_ahead_only_to_a_sharp_turn_on_its_side() -> None:
    """The ``route`` hand-over: the paper's pattern before a gentle turn (or with no route);
    before a turn sharper than ``route_min_turn`` only the look-ahead ray on the turn's side
    counts."""
    follower = WallFollower(WallFollowerCfg(handover="route", route_min_turn=100.0))
    reading = _reading(_wall(2.5), _wall(-2.5))
    reading.lookahead = (math.nan, 3.0)  # an opening ahead on the left, a wall on the right
    assert reading.straight_pattern
    assert follower.in_control(reading, None)  # no route: the paper's hand-over
    assert follower.in_control(reading, 90.0)  # a 90-degree left turn: the paper's
    assert not follower.in_control(reading, 107.0)  # a sharp left turn: the opening hands over
    assert follower.in_control(reading, -107.0)  # a sharp right turn: the right ray sees a wall
    reading.lookahead = (3.0, math.nan)
    assert not follower.in_control(reading, -107.0) and follower.in_control(reading, 107.0)
    blocked = _reading(_wall(2.5), _wall(-2.5), [[FRONT_X + 3.0, 0.0]])  # the pattern broken
    blocked.lookahead = (3.0, 3.0)
    assert not follower.in_control(blocked, None) and not follower.in_control(blocked, 107.0)

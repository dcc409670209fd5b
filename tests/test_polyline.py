"""The one polyline type: arc lengths, positions, headings and projections against closed-form
values on an L-shaped path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lhd_mujoco.util.polyline import Polyline


def test_arc_length_queries_on_an_l_shape() -> None:
    # 10 m east, then 5 m north, climbing 1 m on the second leg
    line = Polyline([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 5.0, 1.0]])
    assert line.length == pytest.approx(15.0)
    np.testing.assert_allclose(line.s, [0.0, 10.0, 15.0])
    np.testing.assert_allclose(line.position(12.5), [10.0, 2.5, 0.5])
    np.testing.assert_allclose(line.position(-3.0), [0.0, 0.0, 0.0])  # clamped
    np.testing.assert_allclose(line.position(99.0), [10.0, 5.0, 1.0])
    assert line.heading_at(4.0) == pytest.approx(0.0)
    assert line.heading_at(13.0) == pytest.approx(math.pi / 2)
    assert line.heading_at(10.0) == pytest.approx(math.pi / 4)  # over the corner
    assert line.project([4.0, -2.0]) == pytest.approx(4.0)
    assert line.project([12.0, 3.0]) == pytest.approx(13.0)
    np.testing.assert_allclose(line.sample(5.0), [0.0, 5.0, 10.0, 15.0])


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="at least 2 points"):
        Polyline([[0.0, 0.0]])
    with pytest.raises(ValueError, match="2 or 3 coordinates"):
        Polyline(np.zeros((4, 5)))

import math

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from sarbot.core.transforms import Pose2D
from sarbot.sim.kinematics import DriveLimits, integrate_arc, limit_twist, odometry_increment, wheel_speeds

LIM = DriveLimits(0.26, 1.82, 2.5, 3.2, 0.26 / 0.033)
R, L = 0.033, 0.287


@given(st.floats(-0.3, 0.3), st.floats(-2, 2))
def test_wheel_speeds_invert_odometry(v: float, w: float) -> None:
    wl, wr = wheel_speeds(v, w, R, L)
    ds, dth = odometry_increment(wl * 0.01, wr * 0.01, R, L)
    assert ds == pytest.approx(v * 0.01, abs=1e-12) and dth == pytest.approx(w * 0.01, abs=1e-12)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-0.26, 0.26), st.floats(-1.82, 1.82))
def test_limits_hold(tv: float, tw: float, pv: float, pw: float) -> None:
    assume(max(abs(s) for s in wheel_speeds(pv, pw, R, L)) <= LIM.max_wheel_speed_radps)  # a reachable state
    v, w = limit_twist(tv, tw, pv, pw, 0.01, LIM, R, L)
    assert abs(v) <= 0.26 + 1e-12 and abs(w) <= 1.82 + 1e-12
    assert abs(v - pv) <= 2.5 * 0.01 + 1e-12 and abs(w - pw) <= 3.2 * 0.01 + 1e-12
    assert max(abs(s) for s in wheel_speeds(v, w, R, L)) <= LIM.max_wheel_speed_radps + 1e-9


def test_integrate_arc_quarter_circle() -> None:
    p = integrate_arc(Pose2D(0, 0, 0), math.pi / 2, math.pi / 2)  # radius 1 m
    assert (p.x, p.y, p.theta) == pytest.approx((1.0, 1.0, math.pi / 2))
    s = integrate_arc(Pose2D(1, 1, math.pi / 2), 0.5, 0.0)
    assert (s.x, s.y) == pytest.approx((1.0, 1.5))


def test_rotation_can_reverse_at_the_wheel_limit() -> None:
    # at the wheels' limit while turning left, a command to turn right must start reversing the turn at once
    v, w = 0.117, 1.0
    for _ in range(10):
        nv, nw = limit_twist(0.2, -0.5, v, w, 0.01, LIM, R, L)
        assert nw == pytest.approx(w - 3.2 * 0.01)
        v, w = nv, nw


def test_feasible_target_is_reached() -> None:
    v, w = 0.0, 0.0
    for _ in range(200):
        v, w = limit_twist(0.1, 0.5, v, w, 0.01, LIM, R, L)
    assert (v, w) == pytest.approx((0.1, 0.5))

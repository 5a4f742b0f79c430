import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.nav.costmap import build_costmap
from sarbot.nav.dwa import (
    DwaParams,
    _distances,
    _nearest_distance,
    clearing_twist,
    dwa_step,
    footprint_centres,
    linspace,
    rollout,
    wheel_limited,
)
from sarbot.sim.kinematics import DriveLimits, limit_twist


def open_costmap() -> object:
    data = np.zeros((100, 100), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return build_costmap(OccupancyGrid(data, 0.05, -2.5, -2.5), 0.23, 0.8, 4.0)


def test_rollout_is_exact_unicycle() -> None:
    tr = rollout(Pose2D(0, 0, 0), np.array([0.2, 0.2]), np.array([0.0, 0.5]), 1.0, 0.1)
    assert tr.shape == (2, 10, 3)
    assert tr[0, -1, 0] == 0.2 * 1.0 and tr[0, -1, 1] == 0.0
    r = 0.2 / 0.5
    assert np.allclose(tr[1, -1, :2], (r * math.sin(0.5), r * (1 - math.cos(0.5))))


def test_follows_a_straight_path_within_the_window() -> None:
    p = DwaParams()
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    res = dwa_step(Pose2D(0, 0, 0), 0.2, 0.0, path, open_costmap(), None, p)
    assert res.valid and res.linear_mps > 0.2 and abs(res.angular_radps) < 0.1
    assert abs(res.linear_mps - 0.2) <= p.linear_accel_mps2 * p.control_period_s + 1e-9
    res = dwa_step(Pose2D(0, 0, 0), 0.0, 0.0, path[::-1] * -1 + [0, 0], open_costmap(), None, p)  # path behind
    assert abs(res.angular_radps) > 0.2 or res.linear_mps < 0.05  # turns rather than racing ahead


def test_avoids_an_obstacle_seen_only_by_the_scan() -> None:
    p = DwaParams()
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    wall = np.stack([np.full(21, 0.5), np.linspace(-0.5, 0.5, 21)], axis=1)  # a board across the path
    res = dwa_step(Pose2D(0, 0, 0), 0.2, 0.0, path, open_costmap(), wall, p)
    tr = res.trajectory_xy
    d = np.min(np.hypot(tr[:, None, 0] + p.footprint_offset_m - wall[None, :, 0], tr[:, None, 1] - wall[None, :, 1]))
    assert not res.valid or d > p.footprint_radius_m - 0.02


def test_all_blocked_is_reported() -> None:
    p = DwaParams()
    ring = np.stack(
        [0.22 * np.cos(np.linspace(0, 2 * math.pi, 90)) - 0.065, 0.22 * np.sin(np.linspace(0, 2 * math.pi, 90))], axis=1
    )
    path = np.stack([np.linspace(0, 2, 41), np.zeros(41)], axis=1)
    res = dwa_step(Pose2D(0, 0, 0), 0.0, 0.0, path, open_costmap(), ring * 0.9, p)
    assert not res.valid and res.linear_mps == 0.0 and res.angular_radps == 0.0


def test_inside_the_inscribed_zone_it_backs_away_from_the_wall_never_towards_it() -> None:
    # every cost in the zone is 253: the clearance field, not the costs, must say which way is out
    p = DwaParams()
    data = np.zeros((100, 100), dtype=np.int8)
    data[56, :] = 100  # a wall along y = 0.3 m
    cm = build_costmap(OccupancyGrid(data, 0.05, -2.5, -2.5), 0.23, 0.8, 4.0)
    path = np.stack([np.linspace(0, 2, 41), np.full(41, 0.2)], axis=1)  # the path hugs the wall

    def clearance(poses: np.ndarray) -> np.ndarray:  # of the footprint centre, (K, 3) poses
        off = p.footprint_offset_m
        return cm.clearance_at(poses[:, 0] + off * np.cos(poses[:, 2]), poses[:, 1] + off * np.sin(poses[:, 2]))

    for theta in (0.0, 0.4, -0.4, 2.0):
        pose = Pose2D(0.0, 0.2, theta)
        here = float(clearance(np.array([[0.0, 0.2, theta]]))[0])
        assert here < 0.23  # inside the zone
        res = dwa_step(pose, 0.0, 0.0, path, cm, None, p)
        assert res.valid
        along = clearance(rollout(pose, np.array([res.linear_mps]), np.array([res.angular_radps]), 1.5, 0.1)[0])
        assert along.min() >= here - 1e-6 and along[-1] > here


@given(st.floats(-0.1, 0.26), st.floats(-1.82, 1.82))
@example(0.259765625, 1.75)  # the cut to the rims' room (0.251 m/s) exceeds one 0.1 s step's 0.25 m/s
def test_wheel_limit_is_the_simulators(v: float, w: float) -> None:
    """Oracle: the twist the DWA rolls out is the one the simulator's drive makes of the command (the window
    aside: the previous twist is the command itself, and a 1 s step lets the speed fall to any rim limit)."""
    lim = DriveLimits(0.26, 1.82, 2.5, 3.2, 0.26 / 0.033)
    sim_v, sim_w = limit_twist(v, w, v, w, 1.0, lim, 0.033, 0.287)
    got_v, got_w = wheel_limited(np.array([v]), np.array([w]), 0.26, 0.287 / 2)
    assert got_v[0] == pytest.approx(sim_v, abs=1e-12) and got_w[0] == pytest.approx(sim_w, abs=1e-12)


def test_a_turn_is_rolled_out_at_the_speed_the_wheels_allow() -> None:
    # a robot already turning on a path that bends left through 90 degrees on a 0.5 m radius
    arc = np.linspace(0, math.pi / 2, 30)
    path = np.stack([0.5 * np.sin(arc), 0.5 - 0.5 * np.cos(arc)], 1)
    for rim, within in ((0.26, True), (0.0, False)):
        p = DwaParams(wheel_rim_speed_mps=rim)
        res = dwa_step(Pose2D(0, 0, 0), 0.2, 0.4, path, open_costmap(), None, p)
        assert res.valid and res.angular_radps > 0.3
        # with the limit the chosen twist is one the wheels make; without it the command asks for more
        assert (res.linear_mps + abs(res.angular_radps) * p.half_track_m <= 0.26 + 1e-9) is within


def disc_costmap(radius_m: float = 0.3) -> object:
    """A round obstacle (a victim) at the origin in a 5 m open map."""
    yy, xx = np.mgrid[0:100, 0:100]
    cx, cy = (xx + 0.5) * 0.05 - 2.5, (yy + 0.5) * 0.05 - 2.5
    data = np.where(np.hypot(cx, cy) <= radius_m, 100, 0).astype(np.int8)
    return build_costmap(OccupancyGrid(data, 0.05, -2.5, -2.5), 0.23, 0.8, 4.0)


def test_clearing_twist_gets_a_robot_tangent_to_an_obstacle_off_its_flank() -> None:
    # random building 19: the robot stood tangent to a victim at the edge of its inscribed zone, the footprint
    # centre behind the axle: spinning swings the back into the zone, backing straight up grazes it
    p = DwaParams()
    cm = disc_costmap()
    # the footprint centre 0.56 m from the disc's centre, the disc behind and to the right, heading along it
    a = math.radians(63.0)
    fx, fy = 0.56 * math.cos(a), 0.56 * math.sin(a)
    theta = a - math.radians(100.0)
    pose = Pose2D(fx - p.footprint_offset_m * math.cos(theta), fy - p.footprint_offset_m * math.sin(theta), theta)

    def centres(traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return footprint_centres(traj, p)

    spin = np.array([[pose.x, pose.y, pose.theta + t] for t in np.linspace(0, 2 * math.pi, 24)])
    assert (cm.cost_at(*centres(spin)) >= 253).any()  # a spin is not clear here
    here = float(cm.clearance_at(*centres(np.array([[pose.x, pose.y, pose.theta]])))[0])
    twist = clearing_twist(pose, cm, None, p)
    assert twist is not None
    traj = rollout(pose, np.array([twist[0]]), np.array([twist[1]]), p.horizon_s, p.step_s)[0]
    assert (cm.cost_at(*centres(traj)) < 253).all()  # the arc stays out of the zone
    assert cm.clearance_at(*centres(traj))[-1] >= here + 0.02


def test_clearing_twist_is_none_where_nothing_is_near_or_nothing_gains() -> None:
    p = DwaParams()
    assert (
        clearing_twist(
            Pose2D(0, 0, 0),
            build_costmap(OccupancyGrid(np.zeros((60, 60), np.int8), 0.05, -1.5, -1.5), 0.23, 0.8, 4.0),
            None,
            p,
        )
        is None
    )
    # boxed in by scan points all round: no arc gains clearance without touching one
    ring = np.stack(
        [0.26 * np.cos(np.linspace(0, 2 * math.pi, 120)), 0.26 * np.sin(np.linspace(0, 2 * math.pi, 120))], 1
    )
    assert clearing_twist(Pose2D(0.065, 0, 0), open_costmap(), ring, p) is None


@given(st.floats(-3, 3), st.floats(-3, 3), st.integers(0, 30))
@example(0.0, 5e-324, 4)  # the step underflows to 0
def test_linspace_is_numpys_to_the_bit(a: float, b: float, n: int) -> None:
    assert linspace(a, b, n) == np.linspace(a, b, n).tolist()


@settings(max_examples=60)
@given(
    st.lists(st.sampled_from([-0.1, 0.0, 0.05, 0.13, 0.2, 0.26]), min_size=1, max_size=40),
    st.lists(st.sampled_from([-2.0, -1.82, -0.5, 0.0, 0.3, 1.0, 1.82]), min_size=1, max_size=40),
)
def test_wheel_limited_is_the_unique_rows_of_the_limited_twists(vs: list[float], ws: list[float]) -> None:
    """Oracle: numpy.unique over the rows of (v cut to the rims' room, w clipped), in its (v, w) order."""
    n = min(len(vs), len(ws))
    v, w = np.array(vs[:n]), np.array(ws[:n])
    wc = np.clip(w, -0.26 / 0.1435, 0.26 / 0.1435)
    room = np.maximum(0.26 - np.abs(wc) * 0.1435, 0.0)
    want = np.unique(np.stack([np.sign(v) * np.minimum(np.abs(v), room), wc], axis=1), axis=0)
    got_v, got_w = wheel_limited(v, w, 0.26, 0.1435)
    np.testing.assert_array_equal(np.stack([got_v, got_w], axis=1), want)


@settings(max_examples=60)
@given(st.integers(1, 30), st.integers(1, 80), st.integers(0, 2**31 - 1))
def test_nearest_distance_is_the_least_hypot(rows: int, points: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.normal(size=rows), rng.normal(size=rows)
    pts = np.round(rng.normal(size=(points, 2)), int(rng.integers(1, 4)))  # ties and near-ties
    want = np.min(np.hypot(x[:, None] - pts[None, :, 0], y[:, None] - pts[None, :, 1]), axis=1)
    np.testing.assert_array_equal(_nearest_distance(x, y, pts), want)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 30), st.integers(1, 12), st.integers(1, 200), st.integers(0, 2**31))
def test_distances_match_every_pair_compared(samples: int, steps: int, points: int, seed: int) -> None:
    """The k-d tree gives what comparing every footprint centre with every scan point gives, bit for bit."""
    rng = np.random.default_rng(seed)
    cx, cy = rng.normal(size=(samples, steps)), rng.normal(size=(samples, steps))
    pts = np.round(rng.normal(size=(points, 2)), int(rng.integers(1, 4)))  # duplicates and ties
    d2 = (cx[..., None] - pts[:, 0]) ** 2 + (cy[..., None] - pts[:, 1]) ** 2
    got = _distances(cx, cy, pts)
    assert got.shape == cx.shape
    want = np.sqrt(d2.min(axis=-1))
    np.testing.assert_array_equal(got, want)
    below = float(rng.uniform(0.05, 1.0))  # bounded: the same below the bound, inf from it on
    np.testing.assert_array_equal(_distances(cx, cy, pts, below), np.where(want < below, want, np.inf))

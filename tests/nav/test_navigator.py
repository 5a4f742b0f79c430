"""The navigator's goal checks, driven with a robot that does not move (a stall)."""

import math

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.nav.navigator import GoalStatus, Navigator, NavParams


def stall(
    goal_xy: tuple[float, float], seconds: float, yaw: float | None = None, tolerance: float | None = None
) -> Navigator:
    grid = OccupancyGrid(np.zeros((80, 80), dtype=np.int8), 0.05, 0.0, 0.0)  # 4 m x 4 m, free
    nav = Navigator(NavParams())
    pose = Pose2D(2.0, 2.0, 0.0)
    nav.navigate_to(goal_xy, 0.0, pose, yaw, stalled_tolerance_m=tolerance)
    for k in range(int(seconds * 10)):
        nav.update(0.1 * k, pose, grid, None)  # the commands are ignored: the robot stays where it is
    return nav


def test_a_stall_close_to_the_goal_reaches_it() -> None:
    nav = stall((2.22, 2.0), 12.0)  # 22 cm off: beyond the 15 cm tolerance, within the 30 cm stalled one
    assert nav.goal is not None and nav.goal.status is GoalStatus.SUCCEEDED
    assert nav.stats.recovery_events == 0


def test_a_stall_close_to_the_goal_still_turns_to_its_heading() -> None:
    nav = stall((2.22, 2.0), 10.5, yaw=1.5)
    assert nav.goal is not None and nav.goal.status is GoalStatus.ACTIVE
    cmd = nav.update(10.6, Pose2D(2.0, 2.0, 0.0), OccupancyGrid(np.zeros((80, 80), np.int8), 0.05, 0.0, 0.0), None)
    assert cmd.linear_mps == 0.0 and cmd.angular_radps > 0  # turning in place towards 1.5 rad
    nav.update(10.7, Pose2D(2.0, 2.0, 1.5), OccupancyGrid(np.zeros((80, 80), np.int8), 0.05, 0.0, 0.0), None)
    assert nav.goal.status is GoalStatus.SUCCEEDED


def test_a_stall_far_from_the_goal_starts_a_recovery() -> None:
    nav = stall((3.0, 2.0), 12.0)  # 1 m off
    assert nav.goal is not None and nav.goal.status is GoalStatus.ACTIVE
    assert nav.stats.recovery_events >= 1


def test_a_goal_can_carry_its_own_stalled_tolerance() -> None:
    # a frontier goal 0.6 m off: reached within the explorer's 0.75 m once one recovery has tried to get nearer
    loose = stall((2.6, 2.0), 30.0, tolerance=0.75)
    assert loose.goal is not None and loose.goal.status is GoalStatus.SUCCEEDED
    assert loose.stats.recovery_events == 1
    # with the navigator's 0.3 m alone the same stall goes on through the recoveries
    strict = stall((2.6, 2.0), 30.0)
    assert strict.goal is not None and strict.goal.status is GoalStatus.ACTIVE and strict.stats.recovery_events >= 2


def two_routes() -> OccupancyGrid:
    """A 6 m x 4 m room split by a wall at x = 3 m with two gaps: a short way at y = 1 m, a long one at y = 3.5 m."""
    data = np.zeros((80, 120), dtype=np.int8)
    data[:, 59:61] = 100
    data[14:26, 59:61] = 0  # gap around y = 1 m
    data[62:74, 59:61] = 0  # gap around y = 3.4 m
    return OccupancyGrid(data, 0.05, 0.0, 0.0)


def test_a_stall_closes_the_stretch_ahead_and_the_replan_takes_the_other_way() -> None:
    grid = two_routes()
    nav = Navigator(NavParams())
    pose = Pose2D(2.6, 1.0, 0.0)  # just before the short way's gap, where the robot (say) cannot get through
    nav.navigate_to((4.0, 1.0), 0.0, pose)
    nav.update(0.0, pose, grid, None)
    assert nav.path is not None and nav.path.points_xy[:, 1].max() < 1.5  # straight through the near gap
    t = 0.0
    while nav.stats.recovery_events == 0:
        t += 0.1
        nav.update(t, pose, grid, None)  # stalled
    assert nav.stats.keep_outs == 1
    while nav.recovering:
        t += 0.1
        nav.update(t, pose, grid, None)
    nav.update(t + 0.1, pose, grid, None)  # the replan after the recovery
    assert nav.path is not None and nav.path.points_xy[:, 1].max() > 3.0  # round by the far gap
    # the stretch opens again after stall_keep_out_s
    later = nav.p.stall_keep_out_s + t + 1.0
    nav.navigate_to((4.0, 1.0), later, pose)
    nav.update(later, pose, grid, None)
    assert nav.path is not None and nav.path.points_xy[:, 1].max() < 1.5


def test_keep_out_off() -> None:
    grid = two_routes()
    nav = Navigator(NavParams(stall_keep_out_m=0.0))
    pose = Pose2D(2.6, 1.0, 0.0)
    nav.navigate_to((4.0, 1.0), 0.0, pose)
    for k in range(200):
        nav.update(0.1 * k, pose, grid, None)
    assert nav.stats.recovery_events >= 1 and nav.stats.keep_outs == 0
    assert nav.path is None or nav.path.points_xy[:, 1].max() < 1.5


def test_a_closed_stretch_gives_way_when_it_is_the_only_way() -> None:
    grid = two_routes()
    nav = Navigator(NavParams())
    pose = Pose2D(2.6, 1.0, 0.0)
    nav.navigate_to((4.0, 1.0), 0.0, pose)
    t = 0.0
    while nav.stats.keep_outs == 0:
        t += 0.1
        nav.update(t, pose, grid, None)
    only_near = grid.data.copy()
    only_near[62:74, 59:61] = 100  # the far gap closes: the stretch before the near one is the only way
    grid = OccupancyGrid(only_near, 0.05, 0.0, 0.0)
    nav.navigate_to((4.0, 1.0), t, pose)
    nav.update(t, pose, grid, None)
    assert nav.path is not None and nav.path.points_xy[:, 1].max() < 1.5  # through the closed stretch after all


def test_pressed_against_an_obstacle_where_spin_and_backup_would_touch_it_the_recovery_drives_an_arc_clear() -> None:
    # random building 19: at the edge of a victim's inscribed zone, the robot stood 190 s in one spot: with the
    # footprint centred behind the axle a spin swings its back into the zone, a straight backup runs into it,
    # and waiting changes nothing. Here: a wall along y = 2 m, the robot at its zone's edge, turned 20 degrees
    # away from it
    data = np.zeros((80, 80), dtype=np.int8)
    data[40, :] = 100
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    nav = Navigator(NavParams())
    off, theta = nav.p.dwa.footprint_offset_m, np.radians(20.0)
    fx, fy = 2.0, 2.025 + 0.26  # the footprint centre 0.26 m from the wall's cells (the zone: 0.23 m)
    pose = Pose2D(fx - off * np.cos(theta), fy - off * np.sin(theta), float(theta))
    nav.navigate_to((3.8, 3.5), 0.0, pose)
    nav.update(0.0, pose, grid, None)
    assert not nav._spin_is_clear(pose) and not nav._backup_is_clear(pose)
    t = 0.0
    while not nav.recovering:
        t += 0.1
        nav.update(t, pose, grid, None)  # stalled
    cmds = set()
    while nav.recovering:
        cmds.add((round(nav._v, 3), round(nav._w, 3)))
        t += 0.1
        nav.update(t, pose, grid, None)
    p = nav.p
    spin_backup_wait = {(0.0, p.spin_speed_radps), (0.0, -p.spin_speed_radps), (-p.backup_speed_mps, 0.0), (0.0, 0.0)}
    assert len(cmds) == 1 and not cmds & spin_backup_wait  # one arc, the one that gains clearance (test_dwa)


def test_a_path_that_holds_is_kept_until_it_is_old_and_one_that_is_blocked_is_replanned() -> None:
    grid = two_routes()
    nav = Navigator(NavParams(path_age_per_m_s=100.0))
    pose = Pose2D(1.0, 1.0, 0.0)
    nav.navigate_to((5.0, 1.0), 0.0, pose)
    nav.update(0.0, pose, grid, None)
    assert nav.stats.plans == 1 and nav.path is not None and nav.path.points_xy[:, 1].max() < 1.5
    for k in range(1, 50):
        nav.update(0.1 * k, pose, grid, None)  # the map unchanged: the path holds
    assert nav.stats.plans == 1
    closed = grid.data.copy()
    closed[14:26, 59:61] = 100  # the near gap shuts: the kept path now runs through a wall
    nav.update(5.0, pose, OccupancyGrid(closed, 0.05, 0.0, 0.0), None)
    assert nav.stats.plans == 2 and nav.path is not None and nav.path.points_xy[:, 1].max() > 3.0
    nav.update(15.1, pose, OccupancyGrid(closed, 0.05, 0.0, 0.0), None)  # old: searched again
    assert nav.stats.plans == 3


def test_a_robot_off_its_path_plans_again() -> None:
    grid = two_routes()
    nav = Navigator(NavParams(path_age_per_m_s=100.0))
    nav.navigate_to((5.0, 1.0), 0.0, Pose2D(1.0, 1.0, 0.0))
    nav.update(0.0, Pose2D(1.0, 1.0, 0.0), grid, None)
    nav.update(1.0, Pose2D(1.0, 1.2, 0.0), grid, None)  # 0.2 m off: within path_deviation_m
    assert nav.stats.plans == 1
    nav.update(2.0, Pose2D(1.0, 2.0, 0.0), grid, None)  # 1 m off
    assert nav.stats.plans == 2


def test_with_no_age_per_metre_every_period_plans() -> None:
    grid = two_routes()
    nav = Navigator(NavParams(path_age_per_m_s=0.0))
    pose = Pose2D(1.0, 1.0, 0.0)
    nav.navigate_to((5.0, 1.0), 0.0, pose)
    for k in range(31):
        nav.update(0.1 * k, pose, grid, None)
    assert nav.stats.plans == 4  # at 0, 1, 2 and 3 s


def test_a_path_whose_cost_rose_is_replanned() -> None:
    """An obstacle seen beside the kept path (not on it) raises its cost: searched again unless told not to."""
    for rise, plans in ((0.1, 2), (math.inf, 1)):
        grid = two_routes()
        nav = Navigator(NavParams(path_age_per_m_s=100.0, path_cost_rise=rise))
        pose = Pose2D(1.0, 1.0, 0.0)
        nav.navigate_to((5.0, 1.0), 0.0, pose)
        nav.update(0.0, pose, grid, None)
        assert nav.path is not None and np.abs(nav.path.points_xy[:, 1] - 1.0).max() < 0.2
        beside = grid.data.copy()
        beside[27:29, 36:44] = 100  # a box 0.35-0.45 m beside the path at x = 1.8-2.2 m
        nav.update(1.0, pose, OccupancyGrid(beside, 0.05, 0.0, 0.0), None)
        assert nav.stats.plans == plans


def test_a_longer_path_is_kept_longer() -> None:
    grid = two_routes()
    plans = []
    for goal_x in (2.0, 4.9):  # paths of 1 m and 3.9 m at 0.5 s per metre: kept 1 s (the period) and 1.95 s
        nav = Navigator(NavParams(path_age_per_m_s=0.5))
        pose = Pose2D(1.0, 1.0, 0.0)
        nav.navigate_to((goal_x, 1.0), 0.0, pose)
        for k in range(41):
            nav.update(0.1 * k, pose, grid, None)
        plans.append(nav.stats.plans)
    assert plans == [5, 3]  # at 0, 1, 2, 3, 4 s; at 0, 2, 4 s

import math

import numpy as np

from sarbot.core.grid import OccupancyGrid
from sarbot.core.transforms import Pose2D
from sarbot.mission.inspect import Inspector
from sarbot.nav.costmap import Costmap, build_costmap
from sarbot.perception.fusion import Track


def room_with_a_box() -> tuple[OccupancyGrid, Costmap]:
    """A 6 m x 6 m walled room with a 1 m box in its middle, at (3, 3), and its costmap."""
    data = np.zeros((120, 120), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[50:70, 50:70] = 100
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    return grid, build_costmap(grid, 0.23, 0.8, 4.0)


def test_viewpoint_is_free_reachable_and_at_distance() -> None:
    grid, cm = room_with_a_box()  # the box is the hazard
    vp = Inspector().viewpoint((3.0, 3.0), grid, cm, Pose2D(1.0, 1.0, 0.0))
    assert vp is not None
    assert math.hypot(vp[0] - 3.0, vp[1] - 3.0) == 1.8 or abs(math.hypot(vp[0] - 3.0, vp[1] - 3.0) - 1.8) < 1e-9
    i, j = grid.world_to_cell(*vp)
    assert grid.data[int(j), int(i)] == 0 and cm.costs[int(j), int(i)] < 200


def test_viewpoint_from_a_robot_stalled_in_the_inscribed_zone() -> None:
    # exploration can end with the robot squeezed beside an object (its cell at cost 253): the sweep must still
    # find the spots reachable from the open cells around it
    grid, cm = room_with_a_box()
    pose = Pose2D(0.2, 3.0, 0.0)  # 0.15 m from the west wall
    i, j = grid.world_to_cell(pose.x, pose.y)
    assert cm.costs[int(j), int(i)] >= 253
    assert Inspector().viewpoint((3.0, 3.0), grid, cm, pose) is not None


def test_only_partially_seen_tracks_are_pending_once() -> None:
    insp = Inspector()
    seen_whole = Track("victim", [1.0], [1.0], [True])
    partial = Track("fire", [5.3], [2.7], [False])
    assert insp.pending([seen_whole, partial]) == [partial]
    insp.done_tracks.add(id(partial))
    assert insp.pending([seen_whole, partial]) == []


def test_a_fire_seen_whole_only_from_afar_is_pending() -> None:
    insp = Inspector(fire_near_view_m=3.0)
    far = Track("fire")
    far.add_view(5.0, 3.0, whole=True, cut=False, frame=Pose2D(1.0, 3.0, 0.0))  # 4 m off
    assert insp.pending([far]) == [far]
    near = Track("fire")
    near.add_view(5.0, 3.0, whole=True, cut=False, frame=Pose2D(2.5, 3.0, 0.0))  # 2.5 m off
    near.add_view(5.0, 3.0, whole=True, cut=False, frame=Pose2D(1.0, 3.0, 0.0))
    victim = Track("victim")
    victim.add_view(5.0, 3.0, whole=True, cut=False, frame=Pose2D(1.0, 3.0, 0.0))  # victims: any whole view
    assert insp.pending([near, victim]) == []


def test_camera_coverage_marks_what_is_in_view() -> None:
    from sarbot.mission.inspect import CameraCoverage

    data = np.zeros((100, 100), dtype=np.int8)
    data[:, 90] = 100  # a wall 2 m east of the camera
    data[:, 10] = 100  # a wall 2 m west, behind it
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cov = CameraCoverage(math.radians(62.0), range_m=4.0)
    before = cov.unseen_clusters(grid)
    assert len(before) == 2
    cov.mark(Pose2D(2.5, 2.5, 0.0), grid)  # looking east
    after = cov.unseen_clusters(grid)
    xs = sorted(round(x, 1) for x, _, _ in after)
    assert xs[0] < 1.0  # the west wall is still unseen
    assert sum(n for _, _, n in after) < sum(n for _, _, n in before)


def test_viewpoint_looks_at_the_unseen_side() -> None:
    """A box seen from the west hides an unseen east face: the viewpoint for that face is east of the box, not the
    nearer west spot (warehouse seed 1 looked at the seen side and never saw the victim behind it)."""
    from sarbot.mission.inspect import CameraCoverage

    data = np.zeros((120, 120), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[50:70, 50:70] = 0
    data[50:70, 50] = data[50:70, 69] = data[50, 50:70] = data[69, 50:70] = 100  # the box's outline (as mapped)
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    cov = CameraCoverage(math.radians(62.0), range_m=4.0)
    for seen_from in (Pose2D(1.0, 3.0, 0.0), Pose2D(3.0, 5.5, -math.pi / 2), Pose2D(3.0, 0.5, math.pi / 2)):
        cov.mark(seen_from, grid)  # the west, north and south faces
    (east,) = cov.unseen_cluster_cells(grid)  # the walls are not objects: only the box's east face is left
    assert east[0] > 3.3
    robot = Pose2D(1.0, 3.0, 0.0)
    plain = Inspector(coverage=cov).viewpoint((3.0, 3.0), grid, cm, robot)
    aimed = Inspector(coverage=cov).viewpoint((3.0, 3.0), grid, cm, robot, east[2])
    assert plain is not None and aimed is not None
    assert plain[0] < 3.0 < aimed[0]
    facing = Pose2D(aimed[0], aimed[1], math.atan2(3.0 - aimed[1], 3.0 - aimed[0]))
    assert cov.visible(facing, grid) & east[2]


def test_viewpoint_sees_the_target_past_what_stands_near_it() -> None:
    # a pillar between the target and the nearest spots: the chosen spot has a clear line to the target
    from sarbot.mission.inspect import line_of_sight

    data = np.zeros((120, 120), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[56:64, 56:64] = 100  # the target box at (3, 3)
    data[56:64, 76:80] = 100  # a pillar 1 m east of it
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    pose = Pose2D(5.5, 3.0, 0.0)  # east of the pillar: the nearest spots at 1.8 m look through it
    vp = Inspector().viewpoint((3.0, 3.0), grid, cm, pose)
    assert vp is not None and line_of_sight(grid, vp, (3.0, 3.0), 0.6)
    assert not line_of_sight(grid, (4.8, 3.0), (3.0, 3.0), 0.6)  # the spot straight east is behind the pillar


def test_a_failed_visit_counts_and_does_not_turn_in_place() -> None:
    from sarbot.nav.navigator import GoalStatus, Navigator

    grid, cm = room_with_a_box()
    nav, insp = Navigator(), Inspector()
    track = Track("victim", [3.0], [3.0], [False], cut=[False])
    pose = Pose2D(1.0, 1.0, 0.0)
    assert insp.step(0.0, pose, [track], grid, lambda: cm, nav) is None and insp.active  # off to a viewpoint
    nav._finish(GoalStatus.FAILED, "no progress: recoveries exhausted")
    cmd = insp.step(1.0, pose, [track], grid, lambda: cm, nav)
    assert insp.inspected == 1 and (cmd is None or cmd.angular_radps == 0.0)


def test_targets_are_visited_nearest_first_hazards_among_them() -> None:
    """A box's unseen face near the robot comes before a hazard seen only in part across the room; the hazard is
    still visited after the sweep has used up its visits."""
    from sarbot.mission.inspect import CameraCoverage
    from sarbot.nav.navigator import GoalStatus, Navigator

    data = np.zeros((120, 240), dtype=np.int8)  # 12 m x 6 m
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[50:70, 30:50] = 100  # a box at (2, 3), never seen by the camera
    grid = OccupancyGrid(data, 0.05, 0.0, 0.0)
    cm = build_costmap(grid, 0.23, 0.8, 4.0)
    far = Track("victim", [10.0], [3.0], [False], cut=[True])
    pose = Pose2D(0.8, 1.0, 0.0)
    nav, insp = Navigator(), Inspector(coverage=CameraCoverage(math.radians(62.0)))
    insp.step(0.0, pose, [far], grid, lambda: cm, nav)
    assert nav.goal is not None  # the box first
    assert math.hypot(nav.goal.goal_xy[0] - 2.0, nav.goal.goal_xy[1] - 3.0) < 2.5
    assert id(far) not in insp.done_tracks
    nav._finish(GoalStatus.FAILED, "test")
    insp.max_visits = 1  # the sweep's visits are used up: the hazard is still looked at
    insp.step(1.0, pose, [far], grid, lambda: cm, nav)
    assert insp.inspected == 1 and id(far) in insp.done_tracks and nav.goal is not None and not nav.goal.done
    assert math.hypot(nav.goal.goal_xy[0] - 10.0, nav.goal.goal_xy[1] - 3.0) < 2.0

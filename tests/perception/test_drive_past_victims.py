"""Issue 5: the two warehouse victims are reported as two hazards over a scripted drive past both (SLAM pose,
camera at 2 Hz, the whole perception node), each close to its true centre.

The same frames go to a second node placed with the true pose (the test's ground truth), which isolates the
perception's own error from the SLAM's."""

import math

import numpy as np

from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.mission.scripted import ScriptedDrive
from sarbot.perception.node import PerceptionNode, PerceptionParams
from sarbot.sim.backend import MujocoRobot
from sarbot.slam.node import SlamNode
from sarbot.world.scenario import load_scenario

ROUTE = [(-2.5, 2.5), (-3.6, 3.6), (-2.0, 1.0), (0.0, -3.8), (0.6, -5.3), (1.9, -5.3)]
VICTIMS = [(-5.0, 5.0), (3.0, -5.0)]


def test_two_victims_two_hazards_over_a_drive() -> None:
    scn = load_scenario("warehouse")
    robot = MujocoRobot(scn, rng=np.random.default_rng(3))
    base_T_scan = pose2d_from_se3(robot.base_T_scan)
    start = Pose2D(*scn.robot.start)
    slam = SlamNode(None, base_T_scan, start)
    node = PerceptionNode(PerceptionParams(fire_detector="hsv"), robot.base_T_camera, base_T_scan)
    truth_node = PerceptionNode(PerceptionParams(fire_detector="hsv"), robot.base_T_camera, base_T_scan)
    drive = ScriptedDrive(ROUTE, start)
    last_scan, next_cam = -1.0, 0.0
    while not drive.done and robot.time_s < 200.0:
        obs = robot.observe()
        if obs.scan is not None and obs.scan_odometry is not None and obs.scan.stamp_s > last_scan:
            last_scan = obs.scan.stamp_s
            slam.process(obs.scan, obs.scan_odometry)
        assert obs.scan_odometry is not None
        pose = slam.pose.compose(obs.scan_odometry.pose.between(obs.odometry.pose))
        if robot.time_s >= next_cam:
            next_cam += 0.5
            image, depth = robot.capture()
            node.process(image, depth, pose, obs.scan)
            truth_node.process(image, depth, robot.ground_truth().pose, obs.scan)
        robot.command(drive.step(pose))
        robot.advance(0.1)
    robot.close()
    assert drive.done
    for n, limit in ((truth_node, 0.05), (node, 0.08)):
        victims = [h for h in n.hazards() if h.kind == "victim"]
        assert len(victims) == 2
        errors = sorted(min(math.hypot(h.x_m - x, h.y_m - y) for h in victims) for x, y in VICTIMS)
        # measured: true pose 0.2 / 0.2 cm; SLAM pose 1.5 / 7.3 cm: the second victim is seen after some 50 s
        # in the open middle, where few scans have enough returns to match and the pose rests on odometry
        # (0.6 degrees of heading from this robot's gyro bias, 0.010 deg/s; 3.1 cm with wheel-only heading)
        assert errors[1] <= limit, errors

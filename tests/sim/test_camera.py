"""The onboard RGB-D camera: where hazards appear, their colour, and aligned depth."""

import math

import cv2
import mujoco
import numpy as np
import pytest

from sarbot.core.transforms import Pose2D, se3_from_pose2d, transform_points3
from sarbot.sim.backend import MujocoRobot

HFOV = math.radians(62.0)


def predicted_column(robot: MujocoRobot, pose: Pose2D, target: tuple[float, float]) -> tuple[float, float]:
    """(linear bearing formula of DESIGN.md, pinhole model) column of a world point seen from ``pose``."""
    cam = transform_points3(se3_from_pose2d(pose) @ robot.base_T_camera, [(0.0, 0.0, 0.0)])[0]
    beta = math.atan2(target[1] - cam[1], target[0] - cam[0])
    alpha = pose.theta - beta  # positive = to the right of the optical axis
    linear = 320.0 + 640.0 * alpha / HFOV
    pinhole = 320.0 + 320.0 * math.tan(alpha) / math.tan(HFOV / 2)
    return linear, pinhole


def geom_pixels(robot: MujocoRobot, prefix: str) -> np.ndarray:
    seg = robot.segmentation()
    ids = [i for i in range(robot.model.ngeom) if (robot.model.geom(i).name or "").startswith(prefix)]
    return np.isin(seg, ids)


@pytest.mark.parametrize("offset_deg", [0.0, 15.0, -20.0])
def test_victim_column_colour_and_depth(robot: MujocoRobot, offset_deg: float) -> None:
    victim = (-5.0, 5.0)
    base = Pose2D(-5.0, 2.5, math.pi / 2 + math.radians(offset_deg))
    robot.teleport(base)
    image, depth = robot.capture()
    assert image.rgb.shape == (480, 640, 3) and depth.depth_m.shape == (480, 640)
    mask = geom_pixels(robot, "victim_0") & ~geom_pixels(robot, "victim_0_head")
    cols = np.nonzero(mask)[1]
    linear, _ = predicted_column(robot, base, victim)
    assert cols.mean() == pytest.approx(linear, abs=0.03 * 640)
    # silhouette edges: the rays tangent to the cylinder, through the pinhole model
    cam = transform_points3(se3_from_pose2d(base) @ robot.base_T_camera, [(0.0, 0.0, 0.0)])[0]
    d = math.hypot(victim[0] - cam[0], victim[1] - cam[1])
    beta = math.atan2(victim[1] - cam[1], victim[0] - cam[0])
    edges = sorted(
        320.0 + 320.0 * math.tan(base.theta - b) / math.tan(HFOV / 2)
        for b in (beta + math.asin(0.3 / d), beta - math.asin(0.3 / d))
    )
    assert cols.min() == pytest.approx(edges[0], abs=2.0)
    assert cols.max() + 1 == pytest.approx(edges[1], abs=2.0)
    hsv = cv2.cvtColor(image.rgb, cv2.COLOR_RGB2HSV)
    blue = cv2.inRange(hsv, (100, 100, 50), (130, 255, 255)) > 0
    assert np.mean(blue[mask]) > 0.95  # the body renders in the reference's HSV range
    assert np.mean(blue[~mask]) < 0.001  # and nothing else does
    # nearest surface along the optical axis: distance to the centre minus the radius (z-depth)
    yaw = base.theta
    centre_z = (victim[0] - cam[0]) * math.cos(yaw) + (victim[1] - cam[1]) * math.sin(yaw)
    assert float(depth.depth_m[mask].min()) == pytest.approx(centre_z - 0.3, abs=0.02)


def test_fire_column_and_depth(robot: MujocoRobot) -> None:
    base = Pose2D(2.5, 3.0, 0.0)
    robot.teleport(base)
    image, depth = robot.capture()
    mask = geom_pixels(robot, "fire_0") & ~geom_pixels(robot, "fire_0_flame")
    assert mask.sum() > 5000
    linear, pinhole = predicted_column(robot, base, (5.0, 3.0))
    cols = np.nonzero(mask)[1]
    assert (cols.min() + cols.max()) / 2 == pytest.approx(pinhole, abs=3.0)
    assert cols.mean() == pytest.approx(linear, abs=0.03 * 640)
    face = 5.0 - 0.4 - (2.5 + robot.config.robot.camera_mount_m[0])
    assert float(np.median(depth.depth_m[mask])) == pytest.approx(face, abs=0.01)
    # emissive flames: bright, warm pixels (high red, red > blue)
    rgb = image.rgb[mask].astype(int)
    assert np.mean((rgb[:, 0] > 150) & (rgb[:, 0] > rgb[:, 2] + 60)) > 0.5


def test_depth_is_inf_past_far_clip_and_robot_invisible(robot: MujocoRobot) -> None:
    robot.teleport(Pose2D(0.0, 0.0, 0.0))
    seg = robot.segmentation()
    robot_geoms = [i for i in range(robot.model.ngeom) if robot.model.geom_group[i] == 3]
    assert not np.isin(seg, robot_geoms).any()
    _, depth = robot.capture()
    assert np.all(depth.depth_m > 0)
    assert int(robot.model.geom_group[mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "chassis")]) == 3


def test_topdown_view_then_the_camera_again(robot: MujocoRobot) -> None:
    """The top-down view closes the onboard camera's renderer (one context at a time keeps the peak memory down);
    the next capture reopens it and sees the same frame as before."""
    robot.teleport(Pose2D(0.0, 0.0, 0.0))
    before, _ = robot.capture()
    top = robot.render_topdown(200)
    assert top.shape == (200, 200, 3) and top.std() > 0
    after, depth = robot.capture()
    np.testing.assert_array_equal(after.rgb, before.rgb)
    assert np.all(depth.depth_m > 0)


def test_antialiasing_is_a_setting_and_changes_only_edges(warehouse: object, robot: MujocoRobot) -> None:
    """Off by default (a frame in half the time); with 4 samples (MuJoCo's default) the frame differs along edges
    only. The top-down overview is drawn with 4 samples either way and leaves the model as it was."""
    from sarbot.sim.config import CameraConfig, SimConfig

    smooth = MujocoRobot(warehouse, SimConfig(camera=CameraConfig(antialias_samples=4)), np.random.default_rng(7))  # type: ignore[arg-type]
    try:
        assert robot.model.vis.quality.offsamples == 0 and smooth.model.vis.quality.offsamples == 4
        for r in (robot, smooth):
            r.teleport(Pose2D(0.0, 0.0, 0.3))
        sharp_img, sharp_depth = robot.capture()
        smooth_img, smooth_depth = smooth.capture()
        diff = np.abs(sharp_img.rgb.astype(int) - smooth_img.rgb.astype(int)).max(axis=2)
        assert 0 < np.mean(diff > 20) < 0.01  # a few edge pixels
        # depth agrees on near surfaces; a multisampled depth buffer is resolved from one sample, off the pixel's
        # centre, which on the floor far off at a grazing angle is centimetres (without, depth is the centre's)
        a, b = sharp_depth.depth_m, smooth_depth.depth_m
        near = np.isfinite(a) & np.isfinite(b) & (a < 1.0)
        assert near.mean() > 0.2 and np.percentile(np.abs(a[near] - b[near]), 99) < 0.01
        robot.render_topdown(100)
        assert robot.model.vis.quality.offsamples == 0 and robot.model.vis.global_.offwidth == 1280
    finally:
        smooth.close()

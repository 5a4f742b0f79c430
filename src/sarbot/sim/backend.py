"""``MujocoRobot``: the simulated TurtleBot3 Waffle in a scenario, implementing the Robot protocol.

Each control tick (``control_hz``) the commanded twist is limited (velocity, acceleration, wheel speed), turned
into wheel speed targets for the velocity servos and the physics is stepped ``physics_hz / control_hz`` times in
C. Wheel odometry integrates the simulated wheel joint angles (so slip and pushing against a wall cause drift),
with extra seeded noise. The LiDAR fires at its own rate on the sim clock. Ground truth is exposed through
:meth:`ground_truth` for metrics only.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from sarbot.core.messages import DepthImage, Image, LaserScan, Odometry, Twist
from sarbot.core.robot import Observation
from sarbot.core.transforms import FloatArray, Pose2D, se3, yaw_from_quat
from sarbot.sim import kinematics as kin
from sarbot.sim import lidar
from sarbot.sim.camera import CameraRenderer
from sarbot.sim.config import SimConfig
from sarbot.sim.mjcf import (
    BASE_BODY,
    GROUP_FLOOR,
    GROUP_ROBOT,
    LEFT_WHEEL,
    ONBOARD_CAMERA,
    RIGHT_WHEEL,
    SCAN_SITE,
    TOPDOWN_CAMERA,
    build_mjcf,
)
from sarbot.world.scenario import Scenario

# Optical frame (x right, y down, z forward) in base_footprint orientation: columns are the optical axes.
_log = logging.getLogger("sarbot.sim")


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warnings go to Python's logging, not to MUJOCO_LOG.TXT in the user's working folder."""
    _log.warning("MuJoCo: %s", message.strip())


mujoco.set_mju_user_warning(_mujoco_warning)

_BASE_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """Simulator truth for metrics: never fed to the autonomy stack."""

    stamp_s: float
    pose: Pose2D
    in_collision: bool
    collisions: int  # collision events (contact onsets) since the start


@runtime_checkable
class TruthSource(Protocol):
    """A backend that knows the truth (a simulator; not part of the Robot protocol, not a real robot)."""

    def ground_truth(self) -> GroundTruth: ...


class MujocoRobot:
    """The Waffle in MuJoCo. ``rng`` drives every noise draw (LiDAR, odometry), so a seed fixes the streams."""

    def __init__(
        self, scenario: Scenario, config: SimConfig | None = None, rng: np.random.Generator | None = None
    ) -> None:
        self.scenario = scenario
        self.config = config or SimConfig()
        self._rng = rng if rng is not None else np.random.default_rng(0)
        built = build_mjcf(scenario, self.config)
        self.mjcf_xml = built.xml
        self.model = mujoco.MjModel.from_xml_string(built.xml, built.assets)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._base_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        self._scan_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, SCAN_SITE)
        self._qadr_l = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, LEFT_WHEEL)])
        self._qadr_r = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, RIGHT_WHEEL)])
        self._robot_geom_set = set(np.flatnonzero(m.geom_group == GROUP_ROBOT).tolist())
        floor_geoms = set(np.flatnonzero(m.geom_group == GROUP_FLOOR).tolist())
        self._world_geom_set = set(range(m.ngeom)) - self._robot_geom_set - floor_geoms  # what the robot may not touch
        rc = self.config.robot
        self._limits = kin.DriveLimits(
            rc.max_linear_mps,
            rc.max_angular_radps,
            rc.max_linear_accel_mps2,
            rc.max_angular_accel_radps2,
            rc.max_linear_mps / rc.wheel_radius_m,
        )
        self._substeps = max(1, round(self.config.physics_hz / self.config.control_hz))
        self._dt_control = self._substeps / self.config.physics_hz
        self._beam_dirs = lidar.beam_directions(self.config.lidar.beams)
        self._camera: CameraRenderer | None = None
        self._topdown: CameraRenderer | None = None
        self.reset(Pose2D(*scenario.robot.start))

    # --- simulator-only controls (tests, dataset generation) -----------------------------------------------
    def reset(self, pose: Pose2D) -> None:
        """Place the robot at ``pose`` at rest, restart time, odometry and counters."""
        mujoco.mj_resetData(self.model, self.data)
        self._set_base_pose(pose)
        mujoco.mj_forward(self.model, self.data)
        self._cmd = Twist()
        self._applied_v = self._applied_w = 0.0
        self._ticks = 0
        self._odom_pose = Pose2D.identity()
        self._odom_v = self._odom_w = 0.0
        self._last_wheels = (float(self.data.qpos[self._qadr_l]), float(self.data.qpos[self._qadr_r]))
        self._last_yaw = pose.theta
        oc = self.config.odometry
        # drawn only when the IMU is used, so that wheel-only runs keep their random streams
        self._gyro_bias_radps = (
            math.radians(oc.gyro_bias_sd_dps) * float(self._rng.standard_normal())
            if oc.heading_source == "imu"
            else 0.0
        )
        self._collisions = 0
        self._in_collision = False
        self._scan_period_ticks = max(1, round(self.config.control_hz / self.config.lidar.rate_hz))
        self._scan: LaserScan | None = None
        self._scan_odom: Odometry | None = None
        self._take_scan()

    def teleport(self, pose: Pose2D) -> None:
        """Move the robot to ``pose`` without resetting time (for tests and data generation); odometry jumps."""
        self._set_base_pose(pose)
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._last_yaw = pose.theta  # a teleport turns neither the wheels nor the gyro

    def _set_base_pose(self, pose: Pose2D) -> None:
        q = self.data.qpos
        q[0:3] = (pose.x, pose.y, 0.0005)
        q[3:7] = (math.cos(pose.theta / 2), 0.0, 0.0, math.sin(pose.theta / 2))

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self.time_s, self._true_pose(), self._in_collision, self._collisions)

    def _true_pose(self) -> Pose2D:
        q = self.data.qpos
        return Pose2D(float(q[0]), float(q[1]), yaw_from_quat(q[3:7]))

    # --- the Robot protocol ------------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._ticks * self._dt_control

    @property
    def base_T_scan(self) -> FloatArray:
        return se3(np.eye(3), self.config.robot.lidar_mount_m)

    @property
    def base_T_camera(self) -> FloatArray:
        return se3(_BASE_R_OPTICAL, self.config.robot.camera_mount_m)

    def observe(self) -> Observation:
        odom = Odometry(self.time_s, self._odom_pose, self._odom_v, self._odom_w)
        return Observation(self.time_s, odom, self._scan, self._scan_odom)

    def command(self, cmd: Twist) -> None:
        if not (math.isfinite(cmd.linear_mps) and math.isfinite(cmd.angular_radps)):
            raise ValueError(f"non-finite velocity command {cmd}")
        self._cmd = cmd

    def advance(self, duration_s: float) -> None:
        ticks = max(0, round(duration_s / self._dt_control))
        for _ in range(ticks):
            self._tick()

    def capture(self) -> tuple[Image, DepthImage]:
        cam = self.config.camera
        if self._camera is None:
            self._camera = CameraRenderer(
                self.model,
                ONBOARD_CAMERA,
                cam.width_px,
                cam.height_px,
                cam.far_m,
                cam.shadows,
                cam.reflections,
            )
        hfov = math.radians(cam.hfov_deg)
        rgb, depth = self._camera.rgbd(self.data)
        return Image(self.time_s, rgb, hfov), DepthImage(self.time_s, depth, hfov)

    def segmentation(self) -> np.ndarray:
        """Geom id per pixel of the onboard camera (ground truth: dataset labels and tests only)."""
        if self._camera is None:
            self.capture()
        assert self._camera is not None
        return self._camera.segmentation(self.data)

    def render_topdown(self, size_px: int = 800) -> np.ndarray:
        """An orthographic top-down view of the whole scenario with the robot (RGB). The onboard camera's renderer
        is closed first (it reopens at the next capture): two rendering contexts at once cost some 100 MB more."""
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if self._topdown is None:
            # the overview is a figure for people: smooth edges
            self._topdown = CameraRenderer(
                self.model, TOPDOWN_CAMERA, size_px, size_px, 1e3, show_robot=True, samples=4
            )
        return self._topdown.rgb(self.data)

    def close(self) -> None:
        for r in (self._camera, self._topdown):
            if r is not None:
                r.close()
        self._camera = self._topdown = None

    # --- internals -------------------------------------------------------------------------------------------
    def _tick(self) -> None:
        rc = self.config.robot
        self._applied_v, self._applied_w = kin.limit_twist(
            self._cmd.linear_mps,
            self._cmd.angular_radps,
            self._applied_v,
            self._applied_w,
            self._dt_control,
            self._limits,
            rc.wheel_radius_m,
            rc.wheel_separation_m,
        )
        wl, wr = kin.wheel_speeds(self._applied_v, self._applied_w, rc.wheel_radius_m, rc.wheel_separation_m)
        self.data.ctrl[0], self.data.ctrl[1] = wl, wr
        mujoco.mj_step(self.model, self.data, nstep=self._substeps)
        self._ticks += 1
        self._update_odometry()
        self._update_contacts()
        if self._ticks % self._scan_period_ticks == 0:
            self._take_scan()

    def _update_odometry(self) -> None:
        rc, oc = self.config.robot, self.config.odometry
        q = self.data.qpos
        ql, qr = float(q[self._qadr_l]), float(q[self._qadr_r])
        dl, dr = ql - self._last_wheels[0], qr - self._last_wheels[1]
        self._last_wheels = (ql, qr)
        if oc.wheel_noise_frac > 0:
            dl += abs(dl) * oc.wheel_noise_frac * float(self._rng.standard_normal())
            dr += abs(dr) * oc.wheel_noise_frac * float(self._rng.standard_normal())
        radius = rc.wheel_radius_m * (1.0 + oc.wheel_radius_error_frac)
        ds, dth = kin.odometry_increment(dl, dr, radius, rc.wheel_separation_m)
        if oc.heading_source == "imu":
            yaw = yaw_from_quat(q[3:7])
            arw = math.radians(oc.gyro_noise_dps_sqrthz) * math.sqrt(self._dt_control)  # angle noise per tick
            dth = (
                math.remainder(yaw - self._last_yaw, 2 * math.pi)
                + self._gyro_bias_radps * self._dt_control
                + arw * float(self._rng.standard_normal())
            )
            self._last_yaw = yaw
        self._odom_pose = kin.integrate_arc(self._odom_pose, ds, dth)
        self._odom_v, self._odom_w = ds / self._dt_control, dth / self._dt_control

    def _update_contacts(self) -> None:
        n = self.data.ncon
        hit = False
        if n:
            # a robot geom touching anything but the floor (or another robot geom) is a collision; a handful of
            # contacts per tick: plain Python over the pairs is cheaper than numpy's per-call overhead
            robot, world = self._robot_geom_set, self._world_geom_set
            for g1, g2 in self.data.contact.geom[:n].tolist():
                if (g1 in robot and g2 in world) or (g2 in robot and g1 in world):
                    hit = True
                    break
        if hit and not self._in_collision:
            self._collisions += 1
        self._in_collision = hit

    def _take_scan(self) -> None:
        lc = self.config.lidar
        origin = self.data.site_xpos[self._scan_site].copy()
        rot = self.data.site_xmat[self._scan_site].reshape(3, 3)
        exact = lidar.cast(self.model, self.data, origin, rot, self._beam_dirs, lc.range_max_m * 2.0)
        ranges = lidar.measure(exact, lc.range_min_m, lc.range_max_m, lc.noise_sd_m, self._rng)
        fc = self.config.faults
        if fc.scan_drop_prob > 0 and self._rng.random() < fc.scan_drop_prob:
            return  # this sweep never arrives: the last one stays the latest
        if fc.lidar_dropout_frac > 0 or fc.lidar_spurious_frac > 0:
            ranges = lidar.inject_faults(
                ranges, lc.range_min_m, lc.range_max_m, fc.lidar_dropout_frac, fc.lidar_spurious_frac, self._rng
            )
        self._scan = LaserScan(self.time_s, 0.0, 2.0 * math.pi / lc.beams, lc.range_min_m, lc.range_max_m, ranges)
        self._scan_odom = Odometry(self.time_s, self._odom_pose, self._odom_v, self._odom_w)

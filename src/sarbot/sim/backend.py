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
    LIDAR_GROUPS,
    ONBOARD_CAMERA,
    RIGHT_WHEEL,
    SCAN_SITE,
    TEAM_LIDAR_GROUPS,
    TOPDOWN_CAMERA,
    build_mjcf,
    robot_name,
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
    collisions: int  # collision events (contact onsets) since the start, a teammate touched included
    robot_collisions: int = 0  # of them, onsets of touching a teammate


@runtime_checkable
class TruthSource(Protocol):
    """A backend that knows the truth (a simulator; not part of the Robot protocol, not a real robot)."""

    def ground_truth(self) -> GroundTruth: ...


class SimWorld:
    """One MuJoCo world of a scenario with ``robots`` Waffles: the model, its state and the control clock that the
    robots in it share (a team's robots step together: :meth:`~sarbot.sim.team.SimTeam.advance`)."""

    def __init__(self, scenario: Scenario, config: SimConfig, robots: int = 1) -> None:
        built = build_mjcf(scenario, config, robots)
        self.mjcf_xml = built.xml
        self.model = mujoco.MjModel.from_xml_string(built.xml, built.assets)
        self.data = mujoco.MjData(self.model)
        self.robots = robots
        self.ticks = 0
        self.substeps = max(1, round(config.physics_hz / config.control_hz))
        self.dt_control = self.substeps / config.physics_hz

    def step(self) -> None:
        """One control period of physics (the robots' commands are applied before, their sensors read after)."""
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self.ticks += 1


class MujocoRobot:
    """The Waffle in MuJoCo. ``rng`` drives every noise draw (LiDAR, odometry), so a seed fixes the streams.
    Alone (``world`` None) it owns its world; in a team (:class:`~sarbot.sim.team.SimTeam`) it is robot ``index``
    of a shared one, sees its teammates with its LiDAR and camera, and counts touching them apart."""

    def __init__(
        self,
        scenario: Scenario,
        config: SimConfig | None = None,
        rng: np.random.Generator | None = None,
        *,
        world: SimWorld | None = None,
        index: int = 0,
    ) -> None:
        self.scenario = scenario
        self.config = config or SimConfig()
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._owns_world = world is None
        self.world = world if world is not None else SimWorld(scenario, self.config)
        self.index = index
        self.mjcf_xml = self.world.mjcf_xml
        self.model, self.data = self.world.model, self.world.data
        m = self.model

        def named(kind: mujoco.mjtObj, name: str) -> int:
            return int(mujoco.mj_name2id(m, kind, robot_name(name, index)))

        self._base_id = named(mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        self._scan_site = named(mujoco.mjtObj.mjOBJ_SITE, SCAN_SITE)
        self._qadr_l = int(m.jnt_qposadr[named(mujoco.mjtObj.mjOBJ_JOINT, LEFT_WHEEL)])
        self._qadr_r = int(m.jnt_qposadr[named(mujoco.mjtObj.mjOBJ_JOINT, RIGHT_WHEEL)])
        self._qadr_base = int(m.jnt_qposadr[named(mujoco.mjtObj.mjOBJ_JOINT, "base_free")])
        self._ctrl = (
            named(mujoco.mjtObj.mjOBJ_ACTUATOR, "motor_left"),
            named(mujoco.mjtObj.mjOBJ_ACTUATOR, "motor_right"),
        )
        own_bodies = {self._base_id} | {b for b in range(m.nbody) if int(m.body_rootid[b]) == self._base_id}
        robot_geoms = set(np.flatnonzero(m.geom_group == GROUP_ROBOT).tolist())
        self._robot_geom_set = {g for g in robot_geoms if int(m.geom_bodyid[g]) in own_bodies}
        self._teammate_geom_set = robot_geoms - self._robot_geom_set
        floor_geoms = set(np.flatnonzero(m.geom_group == GROUP_FLOOR).tolist())
        self._world_geom_set = set(range(m.ngeom)) - robot_geoms - floor_geoms  # what the robot may not touch
        # alone, the LiDAR casts against the world only; in a team also against the teammates, not itself
        self._lidar_groups, self._lidar_exclude = (
            (LIDAR_GROUPS, -1) if self.world.robots == 1 else (TEAM_LIDAR_GROUPS, self._base_id)
        )
        rc = self.config.robot
        self._limits = kin.DriveLimits(
            rc.max_linear_mps,
            rc.max_angular_radps,
            rc.max_linear_accel_mps2,
            rc.max_angular_accel_radps2,
            rc.max_linear_mps / rc.wheel_radius_m,
        )
        self._substeps = self.world.substeps
        self._dt_control = self.world.dt_control
        self._beam_dirs = lidar.beam_directions(self.config.lidar.beams)
        self._camera: CameraRenderer | None = None
        self._topdown: CameraRenderer | None = None
        start = Pose2D(*scenario.robot.start)
        if self._owns_world:
            self.reset(start)

    # --- simulator-only controls (tests, dataset generation) -----------------------------------------------
    def reset(self, pose: Pose2D) -> None:
        """Place the robot at ``pose`` at rest, restart time, odometry and counters (a robot that owns its world;
        a team resets its world as a whole)."""
        if not self._owns_world:
            raise RuntimeError("a team's robot is reset with its team (SimTeam.reset)")
        mujoco.mj_resetData(self.model, self.data)
        self.world.ticks = 0
        self._set_base_pose(pose)
        mujoco.mj_forward(self.model, self.data)
        self._start_state(pose)

    def _start_state(self, pose: Pose2D) -> None:
        """At rest at ``pose`` (already placed and forwarded): command, odometry, counters, the first scan."""
        self._cmd = Twist()
        self._applied_v = self._applied_w = 0.0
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
        self._robot_collisions = 0
        self._in_collision = False
        self._touching_teammate = False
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
        q, a = self.data.qpos, self._qadr_base
        q[a : a + 3] = (pose.x, pose.y, 0.0005)
        q[a + 3 : a + 7] = (math.cos(pose.theta / 2), 0.0, 0.0, math.sin(pose.theta / 2))

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self.time_s, self._true_pose(), self._in_collision, self._collisions, self._robot_collisions)

    def _true_pose(self) -> Pose2D:
        q, a = self.data.qpos, self._qadr_base
        return Pose2D(float(q[a]), float(q[a + 1]), yaw_from_quat(q[a + 3 : a + 7]))

    # --- the Robot protocol ------------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.world.ticks * self._dt_control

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
        if not self._owns_world:
            raise RuntimeError("a team's robots advance together (SimTeam.advance)")
        ticks = max(0, round(duration_s / self._dt_control))
        for _ in range(ticks):
            self._before_step()
            self.world.step()
            self._after_step()

    def capture(self) -> tuple[Image, DepthImage]:
        cam = self.config.camera
        if self._camera is None:
            self._camera = CameraRenderer(
                self.model,
                robot_name(ONBOARD_CAMERA, self.index),
                cam.width_px,
                cam.height_px,
                cam.far_m,
                cam.shadows,
                cam.reflections,
                show_robot=self.world.robots > 1,  # a teammate is in view (the own body is behind the lens)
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
    def _before_step(self) -> None:
        """The command through the drive's limits into wheel speed targets."""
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
        self.data.ctrl[self._ctrl[0]], self.data.ctrl[self._ctrl[1]] = wl, wr

    def _after_step(self) -> None:
        """The sensors after a step: odometry, contacts, the LiDAR when a sweep is due."""
        self._update_odometry()
        self._update_contacts()
        if self.world.ticks % self._scan_period_ticks == 0:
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
            yaw = yaw_from_quat(q[self._qadr_base + 3 : self._qadr_base + 7])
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
        hit = mate = False
        if n:
            # a robot geom touching anything but the floor or itself is a collision (a teammate's too: counted
            # also apart); a handful of contacts per tick: plain Python over the pairs is cheaper than numpy's
            # per-call overhead
            robot, world, team = self._robot_geom_set, self._world_geom_set, self._teammate_geom_set
            for g1, g2 in self.data.contact.geom[:n].tolist():
                other = g2 if g1 in robot else g1 if g2 in robot else -1
                if other in world:
                    hit = True
                elif other in team:
                    hit = mate = True
        if hit and not self._in_collision:
            self._collisions += 1
        if mate and not self._touching_teammate:
            self._robot_collisions += 1
        self._in_collision, self._touching_teammate = hit, mate

    def _take_scan(self) -> None:
        lc = self.config.lidar
        origin = self.data.site_xpos[self._scan_site].copy()
        rot = self.data.site_xmat[self._scan_site].reshape(3, 3)
        exact = lidar.cast(
            self.model,
            self.data,
            origin,
            rot,
            self._beam_dirs,
            lc.range_max_m * 2.0,
            self._lidar_groups,
            self._lidar_exclude,
        )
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

"""``sarbot sim-serve``: the MuJoCo simulator as a ROS 2 TurtleBot3 Waffle over DDS, so that a ROS 2 stack (SLAM
Toolbox, Nav2, RViz2) or ``sarbot run --robot ros2`` can drive sarbot's worlds instead of Gazebo's.

It publishes what the Waffle's bringup does, with its topic names, frames and QoS: /scan (sensor data QoS, frame
base_scan), /odom (odom -> base_footprint) with /tf, /tf_static (latched: base_footprint -> base_scan and the
camera's optical frame), /camera/image_raw (rgb8), /camera/depth/image_raw (32FC1), /camera/camera_info, and
/clock (the simulator's time, for use_sim_time); it follows /cmd_vel (geometry_msgs/Twist or TwistStamped).
The simulator runs at ``rate`` times real time; the last command holds until a new one arrives (set
``cmd_timeout_s`` to stop the robot when commands stop).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sarbot.core.messages import Twist
from sarbot.io import dds, rosmsg
from sarbot.sim.backend import MujocoRobot
from sarbot.world.scenario import Scenario

STEP_S = 0.01  # the served simulator's step (the Waffle's drive runs at 100 Hz)


@dataclass(frozen=True, slots=True)
class ServeOptions:
    rate: float = 1.0  # times real time (0: as fast as the machine goes)
    domain: int | None = None
    odom_hz: float = 30.0  # as turtlebot3_node
    camera_hz: float = 5.0  # 0: no camera topics
    cmd_timeout_s: float = 0.0  # > 0: a zero command when none came for this long (sim seconds)
    seed: int = 1


class SimServer:
    """The served simulator: :meth:`step` advances it by one step and publishes what is due."""

    def __init__(self, scenario: Scenario, options: ServeOptions) -> None:
        self.o = options
        self.robot = MujocoRobot(scenario, rng=np.random.default_rng(options.seed))
        self.bus = dds.Bus(options.domain)
        pub = self.bus.publisher
        self.pubs = {
            "/clock": pub("/clock", "rosgraph_msgs/msg/Clock", dds.DEFAULT),
            "/odom": pub("/odom", "nav_msgs/msg/Odometry", dds.DEFAULT),
            "/tf": pub("/tf", "tf2_msgs/msg/TFMessage", dds.DEFAULT),
            "/tf_static": pub("/tf_static", "tf2_msgs/msg/TFMessage", dds.LATCHED),
            "/scan": pub("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA),
        }
        if options.camera_hz > 0:
            self.pubs["/camera/image_raw"] = pub("/camera/image_raw", "sensor_msgs/msg/Image", dds.SENSOR_DATA)
            self.pubs["/camera/depth/image_raw"] = pub(
                "/camera/depth/image_raw", "sensor_msgs/msg/Image", dds.SENSOR_DATA
            )
            self.pubs["/camera/camera_info"] = pub("/camera/camera_info", "sensor_msgs/msg/CameraInfo", dds.DEFAULT)
        self.cmd_subs = [
            self.bus.subscription("/cmd_vel", "geometry_msgs/msg/Twist", dds.DEFAULT),
        ]
        self._last_scan = -1.0
        self._next_odom = 0.0
        self._next_cam = 0.0
        self._last_cmd_s = 0.0
        self.commands = 0
        t0 = self.robot.time_s
        self.pubs["/tf_static"].publish(
            rosmsg.tf_message(
                [
                    rosmsg.transform_msg(t0, rosmsg.BASE, rosmsg.SCAN, self.robot.base_T_scan),
                    rosmsg.transform_msg(t0, rosmsg.BASE, rosmsg.CAMERA, self.robot.base_T_camera),
                ]
            )
        )

    def step(self) -> None:
        r = self.robot
        for sub in self.cmd_subs:
            msgs = sub.take()
            if msgs:
                r.command(rosmsg.twist_from(msgs[-1]))
                self._last_cmd_s = r.time_s
                self.commands += len(msgs)
        if self.o.cmd_timeout_s > 0 and r.time_s - self._last_cmd_s > self.o.cmd_timeout_s:
            r.command(Twist())
        r.advance(STEP_S)
        t = r.time_s
        self.pubs["/clock"].publish(rosmsg.clock_msg(t))
        obs = r.observe()
        if t >= self._next_odom - 1e-9:
            self.pubs["/odom"].publish(rosmsg.odometry_msg(obs.odometry))
            se3 = rosmsg.se3_of_pose2d(obs.odometry.pose)
            self.pubs["/tf"].publish(rosmsg.tf_message([rosmsg.transform_msg(t, rosmsg.ODOM, rosmsg.BASE, se3)]))
            self._next_odom = t + 1.0 / self.o.odom_hz
        if obs.scan is not None and obs.scan.stamp_s > self._last_scan:
            self._last_scan = obs.scan.stamp_s
            self.pubs["/scan"].publish(rosmsg.laserscan_msg(obs.scan))
        if self.o.camera_hz > 0 and t >= self._next_cam - 1e-9:
            image, depth = r.capture()
            self.pubs["/camera/image_raw"].publish(rosmsg.image_msg(image))
            self.pubs["/camera/depth/image_raw"].publish(rosmsg.depth_msg(depth))
            h, w = image.rgb.shape[:2]
            self.pubs["/camera/camera_info"].publish(rosmsg.camera_info_msg(t, w, h, image.hfov_rad))
            self._next_cam = t + 1.0 / self.o.camera_hz

    def serve(self, until_s: float | None = None, on_second: Callable[[SimServer], None] | None = None) -> None:
        """Step at ``rate`` times real time until ``until_s`` of sim time (or forever; Ctrl-C ends it)."""
        wall0, sim0 = time.monotonic(), self.robot.time_s
        next_report = sim0 + 1.0
        while until_s is None or self.robot.time_s < until_s:
            self.step()
            if self.o.rate > 0:
                ahead = (self.robot.time_s - sim0) / self.o.rate - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
            if on_second is not None and self.robot.time_s >= next_report:
                on_second(self)
                next_report += 1.0

    def close(self) -> None:
        self.robot.close()

"""``Ros2Robot``: a backend of the Robot protocol over ROS 2 (DDS, :mod:`sarbot.io.dds`), for a TurtleBot3 Waffle,
a Gazebo world or ``sarbot sim-serve``.

It subscribes /scan (sensor data QoS), /odom, /tf_static (latched: the mounting transforms), the camera
(/camera/image_raw rgb8 or bgr8, or its /compressed JPEG; /camera/depth/image_raw 32FC1 or 16UC1;
/camera/camera_info); /imu is not needed (a TurtleBot3's /odom already takes its heading from the gyro) and, with
``use_sim_time``, /clock; it publishes /cmd_vel (geometry_msgs/Twist, or TwistStamped as Jazzy's Nav2 sends it).
Time comes from the message stamps: :meth:`advance` waits until the clock (/clock, else the newest stamp seen)
has moved on by the duration; every time the stack sees counts from the first stamp received (a real robot's
clock reads seconds since 1970). A scan's odometry is interpolated between the two odometry messages around its stamp
(as a tf lookup at the scan's time would give). A topic with no publisher within ``timeout_s`` raises
:class:`Ros2TopicError` naming it.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from sarbot.core.messages import DepthImage, Image, LaserScan, Odometry, Twist
from sarbot.core.robot import Observation
from sarbot.core.transforms import FloatArray, Pose2D
from sarbot.io import dds, rosmsg

WAFFLE_SCAN = np.array([[1, 0, 0, -0.064], [0, 1, 0, 0.0], [0, 0, 1, 0.122], [0, 0, 0, 1]], dtype=np.float64)
OPTICAL = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


class Ros2TopicError(RuntimeError):
    """An expected ROS 2 topic has no publisher (or no message) in time: the message names it."""


@dataclass(frozen=True, slots=True)
class Ros2Options:
    domain: int | None = None  # None: ROS_DOMAIN_ID, else 0
    use_sim_time: bool = True  # time from /clock (a simulator); False: the newest message stamp
    twist_stamped: bool = False  # /cmd_vel as geometry_msgs/TwistStamped (Jazzy's Nav2)
    camera: bool = True
    compressed: bool = False  # colour from /camera/image_raw/compressed (sensor_msgs/CompressedImage)
    timeout_s: float = 10.0  # for the first message of each required topic (wall seconds)
    hfov_rad: float = math.radians(62.0)  # until a camera_info says otherwise


class Ros2Robot:
    """The Robot protocol over DDS (see the module docstring). No ground truth: a real robot has none."""

    def __init__(self, options: Ros2Options | None = None) -> None:
        self.o = options or Ros2Options()
        self.bus = dds.Bus(self.o.domain)
        sub = self.bus.subscription
        self._scan_sub = sub("/scan", "sensor_msgs/msg/LaserScan", dds.SENSOR_DATA)
        self._odom_sub = sub("/odom", "nav_msgs/msg/Odometry", dds.DEFAULT)
        self._tf_static_sub = sub("/tf_static", "tf2_msgs/msg/TFMessage", dds.LATCHED)
        self._clock_sub = sub("/clock", "rosgraph_msgs/msg/Clock", dds.DEFAULT) if self.o.use_sim_time else None
        colour = ("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage")
        colour = colour if self.o.compressed else ("/camera/image_raw", "sensor_msgs/msg/Image")
        self._img_sub = sub(*colour, dds.SENSOR_DATA) if self.o.camera else None
        self._depth_sub = (
            sub("/camera/depth/image_raw", "sensor_msgs/msg/Image", dds.SENSOR_DATA) if self.o.camera else None
        )
        self._info_sub = (
            sub("/camera/camera_info", "sensor_msgs/msg/CameraInfo", dds.DEFAULT) if self.o.camera else None
        )
        msgtype = "geometry_msgs/msg/TwistStamped" if self.o.twist_stamped else "geometry_msgs/msg/Twist"
        self._cmd_pub = self.bus.publisher("/cmd_vel", msgtype, dds.DEFAULT)
        self._cmd_type = msgtype
        self._odoms: deque[Odometry] = deque(maxlen=200)
        self._scan: LaserScan | None = None
        self._image: Image | None = None
        self._depth: DepthImage | None = None
        self._scans: deque[LaserScan] = deque(maxlen=8)
        self._images: deque[Image] = deque(maxlen=8)
        self._depths: deque[DepthImage] = deque(maxlen=8)
        self._clock_s: float | None = None
        self._newest_s = 0.0
        self._t0: float | None = None
        self._base_T_scan = WAFFLE_SCAN
        self._base_T_cam = self._default_camera()
        self._static_seen = False
        self._wait_for_first()

    @staticmethod
    def _default_camera() -> FloatArray:
        M = OPTICAL.copy()
        M[:3, 3] = (0.069, -0.047, 0.107)  # the Waffle's camera mount
        return M

    # --- receiving ------------------------------------------------------------------------------------------
    def _rel(self, t_s: float) -> float:
        """A stamp as the stack sees it: seconds since the first stamp received."""
        if self._t0 is None:
            self._t0 = t_s
        return t_s - self._t0

    def _spin(self) -> None:
        for m in self._odom_sub.take():
            odom = rosmsg.odometry_from(m)
            odom = replace(odom, stamp_s=self._rel(odom.stamp_s))
            self._odoms.append(odom)
            self._newest_s = max(self._newest_s, odom.stamp_s)
        for m in self._scan_sub.take():
            scan = rosmsg.laserscan_from(m)
            scan = replace(scan, stamp_s=self._rel(scan.stamp_s))
            self._scans.append(scan)
            self._newest_s = max(self._newest_s, scan.stamp_s)
        # the newest sweep the odometry has caught up with: its pose is interpolated, never extrapolated
        latest_odom = self._odoms[-1].stamp_s + 1e-6 if self._odoms else -math.inf
        for scan in reversed(self._scans):
            if scan.stamp_s <= latest_odom:
                self._scan = scan
                break
        for m in self._tf_static_sub.take():
            self._static_seen = True
            for tf in m.transforms:
                child = tf.child_frame_id
                if child in (rosmsg.SCAN, "base_scan") or "laser" in child or child.endswith("scan"):
                    self._base_T_scan = rosmsg.matrix_of(tf.transform)
                elif "optical" in child:
                    self._base_T_cam = rosmsg.matrix_of(tf.transform)
        if self._clock_sub is not None:
            for m in self._clock_sub.take():
                self._clock_s = self._rel(rosmsg.time_s(m.clock))
        if self._info_sub is not None:
            for m in self._info_sub.take():
                self.o = _with_hfov(self.o, rosmsg.hfov_from_camera_info(m))
        if self._img_sub is not None and self._depth_sub is not None:
            for m in self._img_sub.take():
                img = (
                    rosmsg.image_from(m, self.o.hfov_rad)
                    if self.o.compressed
                    else rosmsg.raw_image_from(m, self.o.hfov_rad)
                )
                self._images.append(replace(img, stamp_s=self._rel(img.stamp_s)))
            for m in self._depth_sub.take():
                d = rosmsg.depth_from(m, self.o.hfov_rad)
                self._depths.append(replace(d, stamp_s=self._rel(d.stamp_s)))
            # colour and depth arrive on two topics: the newest pair taken at the same instant, and no newer than
            # the odometry (the frame is placed from the odometry at its stamp, interpolated, never extrapolated)
            latest = self._odoms[-1].stamp_s + 1e-6 if self._odoms else math.inf
            for img in reversed(self._images):
                if img.stamp_s > latest:
                    continue
                same = [d for d in self._depths if abs(d.stamp_s - img.stamp_s) < 1e-6]
                if same:
                    self._image, self._depth = img, same[-1]
                    break

    def _wait_for_first(self) -> None:
        need: dict[str, Callable[[], bool]] = {
            "/odom": lambda: bool(self._odoms),
            "/scan": lambda: self._scan is not None,
            "/tf_static": lambda: self._static_seen,
        }
        if self._clock_sub is not None:
            need["/clock"] = lambda: self._clock_s is not None
        if self.o.camera:
            need[self._img_sub.ros_topic if self._img_sub is not None else "/camera"] = lambda: self._image is not None
            need["/camera/depth/image_raw"] = lambda: self._depth is not None
        deadline = time.monotonic() + self.o.timeout_s
        while time.monotonic() < deadline:
            self._spin()
            if all(ok() for ok in need.values()):
                return
            time.sleep(0.01)
        missing = [t for t, ok in need.items() if not ok()]
        raise Ros2TopicError(
            f"no message on {', '.join(missing)} within {self.o.timeout_s:g} s "
            f"(ROS domain {self.bus.domain}; is the robot or sarbot sim-serve running?)"
        )

    # --- the Robot protocol ---------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._clock_s if self._clock_s is not None else self._newest_s

    @property
    def base_T_scan(self) -> FloatArray:
        return self._base_T_scan

    @property
    def base_T_camera(self) -> FloatArray:
        return self._base_T_cam

    def observe(self) -> Observation:
        self._spin()
        odom = self._odoms[-1]
        scan = self._scan
        return Observation(self.time_s, odom, scan, self.odometry_at(scan.stamp_s) if scan is not None else None)

    def odometry_at(self, t_s: float) -> Odometry:
        """The odometry at ``t_s``, interpolated between the messages around it (the nearest at the ends). The
        mission places a camera frame from the pose at the frame's stamp through this (frames lag the odometry)."""
        odoms = list(self._odoms)
        after = next((k for k, o in enumerate(odoms) if o.stamp_s >= t_s), None)
        if after is None:
            return odoms[-1]
        if after == 0:
            return odoms[0]
        a, b = odoms[after - 1], odoms[after]
        w = (t_s - a.stamp_s) / max(b.stamp_s - a.stamp_s, 1e-9)
        d = a.pose.between(b.pose)
        step = Pose2D(w * d.x, w * d.y, w * d.theta)
        return Odometry(t_s, a.pose.compose(step), b.linear_mps, b.angular_radps)

    def capture(self) -> tuple[Image, DepthImage]:
        self._spin()
        if self._image is None or self._depth is None:
            raise Ros2TopicError("no camera frame: the robot publishes no /camera/image_raw and depth")
        return self._image, self._depth

    def command(self, cmd: Twist) -> None:
        msg = rosmsg.twist_stamped_msg(self.time_s, cmd) if self.o.twist_stamped else rosmsg.twist_msg(cmd)
        self._cmd_pub.publish(msg)

    def advance(self, duration_s: float) -> None:
        """Wait (in real time) until the robot's clock has moved on by ``duration_s``."""
        target = self.time_s + duration_s
        deadline = time.monotonic() + max(self.o.timeout_s, 10 * duration_s)
        while self.time_s < target - 1e-9:
            if time.monotonic() > deadline:
                raise Ros2TopicError(f"the robot's clock stopped at {self.time_s:.3f} s (no /clock or /odom)")
            time.sleep(0.0005)
            self._spin()

    def stop(self) -> None:
        """A zero velocity command, sent a few times (best effort at the end of a mission)."""
        for _ in range(3):
            self.command(Twist())
            time.sleep(0.02)


def _with_hfov(o: Ros2Options, hfov: float) -> Ros2Options:
    return o if abs(o.hfov_rad - hfov) < 1e-9 else replace(o, hfov_rad=hfov)


class Ros2OutputSink:
    """sarbot's live outputs on ROS 2 for RViz2 and Foxglove, as a recording sink (``emit(topic, t, msg)``):
    /map (latched), /plan, /hazards (visualization_msgs/MarkerArray) and /tf map -> odom. The robot's own
    topics (/scan, /odom, odom -> base_footprint, the camera) are not republished."""

    OUTPUTS: ClassVar[dict[str, tuple[str, dds.QosProfile]]] = {
        "/map": ("nav_msgs/msg/OccupancyGrid", dds.LATCHED),
        "/plan": ("nav_msgs/msg/Path", dds.DEFAULT),
        "/hazards": ("visualization_msgs/msg/MarkerArray", dds.DEFAULT),
        "/tf": ("tf2_msgs/msg/TFMessage", dds.DEFAULT),
    }

    def __init__(self, domain: int | None = None) -> None:
        self.bus = dds.Bus(domain)
        self.pubs = {t: self.bus.publisher(t, mt, q) for t, (mt, q) in self.OUTPUTS.items()}

    def emit(self, topic: str, t_s: float, msg: Any) -> None:
        if topic == "/tf":
            ours = [tf for tf in msg.transforms if tf.header.frame_id == rosmsg.MAP]
            if not ours:
                return
            msg = rosmsg.tf_message(ours)
        pub = self.pubs.get(topic)
        if pub is not None:
            pub.publish(msg)

    def close(self, complete: bool = True) -> None:
        self.pubs.clear()

"""sarbot messages <-> ROS 2 messages (rosbags' pure-Python types; no ROS installation).

Standard types only: sensor_msgs/LaserScan, nav_msgs/Odometry, tf2_msgs/TFMessage, nav_msgs/OccupancyGrid,
nav_msgs/Path, geometry_msgs/Twist, sensor_msgs/CompressedImage and CameraInfo, visualization_msgs/MarkerArray.
Frames follow REP 105 (map -> odom -> base_footprint) with the TurtleBot3's sensor frames (base_scan, and the
camera's optical frame camera_optical: x right, y down, z forward). Message definitions are ROS 2 Jazzy's, and
MCAP files carry them, so Foxglove and ``ros2 bag`` decode them without sarbot.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import DepthImage, Hazard, Image, LaserScan, Odometry, Twist
from sarbot.core.transforms import Pose2D

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
FloatArray = npt.NDArray[np.float64]

MAP, ODOM, BASE, SCAN, CAMERA, WORLD = "map", "odom", "base_footprint", "base_scan", "camera_optical", "world"
MARKER_ADD, MARKER_DELETEALL = 0, 3  # visualization_msgs/Marker actions
MARKER_CUBE, MARKER_CYLINDER, MARKER_TEXT = 1, 3, 9  # and types (TEXT_VIEW_FACING)
HAZARD_RGBA = {"fire": (1.0, 0.4, 0.0, 0.9), "smoke": (0.5, 0.5, 0.5, 0.7), "victim": (0.15, 0.25, 1.0, 0.9)}


def stamp(t_s: float) -> Any:
    sec = math.floor(t_s)
    return T["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=round((t_s - sec) * 1e9) % 1_000_000_000)


def stamp_ns(t_s: float) -> int:
    return round(t_s * 1e9)


def header(t_s: float, frame: str) -> Any:
    return T["std_msgs/msg/Header"](stamp=stamp(t_s), frame_id=frame)


def time_s(msg_stamp: Any) -> float:
    return float(msg_stamp.sec) + float(msg_stamp.nanosec) * 1e-9


def _quat_yaw(theta: float) -> Any:
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def yaw_of(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_msg(p: Pose2D) -> Any:
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=p.x, y=p.y, z=0.0), orientation=_quat_yaw(p.theta)
    )


def transform_msg(t_s: float, parent: str, child: str, T44: FloatArray) -> Any:
    """A geometry_msgs/TransformStamped from a 4x4 homogeneous transform parent_T_child."""
    qx, qy, qz, qw = Rotation.from_matrix(T44[:3, :3]).as_quat()
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(t_s, parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(T44[0, 3]), y=float(T44[1, 3]), z=float(T44[2, 3])),
            rotation=T["geometry_msgs/msg/Quaternion"](x=float(qx), y=float(qy), z=float(qz), w=float(qw)),
        ),
    )


def _check_quaternion(q: Any) -> None:
    n = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not math.isfinite(n) or n < 1e-6:
        raise ValueError(f"orientation quaternion ({q.x:g}, {q.y:g}, {q.z:g}, {q.w:g}) is not a rotation")


def matrix_of(tf: Any) -> FloatArray:
    """4x4 parent_T_child of a geometry_msgs/Transform (ValueError for a zero or non-finite quaternion)."""
    r = tf.rotation
    _check_quaternion(r)
    M = np.eye(4)
    M[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
    M[:3, 3] = (tf.translation.x, tf.translation.y, tf.translation.z)
    return M


def se3_of_pose2d(p: Pose2D) -> FloatArray:
    c, s = math.cos(p.theta), math.sin(p.theta)
    M = np.eye(4)
    M[:2, :2] = ((c, -s), (s, c))
    M[:2, 3] = (p.x, p.y)
    return M


def tf_message(transforms: list[Any]) -> Any:
    return T["tf2_msgs/msg/TFMessage"](transforms=transforms)


def laserscan_msg(scan: LaserScan) -> Any:
    n = scan.ranges_m.size
    return T["sensor_msgs/msg/LaserScan"](
        header=header(scan.stamp_s, scan.frame_id),
        angle_min=scan.angle_min_rad,
        angle_max=scan.angle_min_rad + scan.angle_increment_rad * (n - 1),
        angle_increment=scan.angle_increment_rad,
        time_increment=0.0,
        scan_time=0.2,
        range_min=scan.range_min_m,
        range_max=scan.range_max_m,
        ranges=scan.ranges_m.astype(np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


def laserscan_from(msg: Any) -> LaserScan:
    """A sensor_msgs/LaserScan as a :class:`LaserScan`; ValueError for one no sensor could produce (an
    increment that is zero or not finite, range limits out of order)."""
    inc, lo, hi = float(msg.angle_increment), float(msg.range_min), float(msg.range_max)
    if not (math.isfinite(inc) and abs(inc) > 1e-9 and math.isfinite(float(msg.angle_min))):
        raise ValueError(f"angle_increment {inc!r} / angle_min {float(msg.angle_min)!r}: not a sweep")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"range_min {lo!r} and range_max {hi!r} are out of order")
    return LaserScan(
        time_s(msg.header.stamp),
        float(msg.angle_min),
        float(msg.angle_increment),
        float(msg.range_min),
        float(msg.range_max),
        np.asarray(msg.ranges, dtype=np.float64),
        msg.header.frame_id or SCAN,
    )


def _cov36(diag: tuple[float, ...]) -> FloatArray:
    c = np.zeros(36)
    c[[0, 7, 14, 21, 28, 35]] = diag
    return c


def odometry_msg(odom: Odometry, frame: str = ODOM, child: str = BASE) -> Any:
    return T["nav_msgs/msg/Odometry"](
        header=header(odom.stamp_s, frame),
        child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose_msg(odom.pose), covariance=_cov36((1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3))
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=twist_msg(Twist(odom.linear_mps, odom.angular_radps)),
            covariance=_cov36((1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3)),
        ),
    )


def odometry_from(msg: Any) -> Odometry:
    """A nav_msgs/Odometry as an :class:`Odometry`; ValueError for a zero quaternion or a non-finite value."""
    p = msg.pose.pose
    _check_quaternion(p.orientation)
    if not math.isfinite(float(p.position.x) + float(p.position.y)):
        raise ValueError("position is not finite")
    return Odometry(
        time_s(msg.header.stamp),
        Pose2D(float(p.position.x), float(p.position.y), yaw_of(p.orientation)),
        float(msg.twist.twist.linear.x),
        float(msg.twist.twist.angular.z),
    )


def twist_msg(cmd: Twist) -> Any:
    V = T["geometry_msgs/msg/Vector3"]
    return T["geometry_msgs/msg/Twist"](
        linear=V(x=cmd.linear_mps, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=cmd.angular_radps)
    )


def occupancy_grid_msg(t_s: float, grid: OccupancyGrid) -> Any:
    """Row-major from the lower-left cell, as nav_msgs/OccupancyGrid; sarbot's data[j, i] is already that."""
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=stamp(t_s),
        resolution=float(grid.resolution_m),
        width=grid.width,
        height=grid.height,
        origin=pose_msg(Pose2D(grid.origin_x_m, grid.origin_y_m, 0.0)),
    )
    return T["nav_msgs/msg/OccupancyGrid"](
        header=header(t_s, MAP), info=info, data=np.ascontiguousarray(grid.data, dtype=np.int8).reshape(-1)
    )


def occupancy_grid_from(msg: Any) -> OccupancyGrid:
    info = msg.info
    data = np.asarray(msg.data, dtype=np.int8).reshape(int(info.height), int(info.width))
    return OccupancyGrid(data, float(info.resolution), float(info.origin.position.x), float(info.origin.position.y))


def path_msg(t_s: float, points_xy: FloatArray) -> Any:
    poses = []
    for k, (x, y) in enumerate(points_xy):
        nx, ny = points_xy[min(k + 1, len(points_xy) - 1)]
        yaw = math.atan2(ny - y, nx - x) if k + 1 < len(points_xy) else 0.0
        poses.append(
            T["geometry_msgs/msg/PoseStamped"](header=header(t_s, MAP), pose=pose_msg(Pose2D(float(x), float(y), yaw)))
        )
    return T["nav_msgs/msg/Path"](header=header(t_s, MAP), poses=poses)


def compressed_image_msg(image: Image, quality: int = 80) -> Any:
    ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(image.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("cannot encode the camera frame as JPEG")
    return T["sensor_msgs/msg/CompressedImage"](
        header=header(image.stamp_s, image.frame_id), format="rgb8; jpeg compressed bgr8", data=jpg.reshape(-1)
    )


def image_from(msg: Any, hfov_rad: float) -> Image:
    bgr = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("cannot decode a compressed camera frame")
    rgb = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    return Image(time_s(msg.header.stamp), rgb, hfov_rad, msg.header.frame_id or CAMERA)


def camera_info_msg(t_s: float, width_px: int, height_px: int, hfov_rad: float, frame: str = CAMERA) -> Any:
    """Pinhole intrinsics (sarbot's pixel_ray model: square pixels, principal point at the centre)."""
    f = (width_px / 2.0) / math.tan(hfov_rad / 2.0)
    cx, cy = (width_px - 1) / 2.0, (height_px - 1) / 2.0
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(t_s, frame),
        height=height_px,
        width=width_px,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([f, 0, cx, 0, f, cy, 0, 0, 1], dtype=np.float64),
        r=np.eye(3).reshape(-1),
        p=np.array([f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0,
        binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def hfov_from_camera_info(msg: Any) -> float:
    return 2.0 * math.atan((float(msg.width) / 2.0) / float(msg.k[0]))


def hazard_markers(t_s: float, hazards: list[Hazard]) -> Any:
    """One cylinder per hazard (smoke wide and grey) and a text label above it; DELETEALL first, so the array
    is the current list."""
    V, C = T["geometry_msgs/msg/Vector3"], T["std_msgs/msg/ColorRGBA"]
    M = T["visualization_msgs/msg/Marker"]
    dur = T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)

    def marker(
        k: int, ns: str, mtype: int, h: Hazard | None, z: float, scale: tuple[float, float, float], text: str = ""
    ) -> Any:
        rgba = HAZARD_RGBA.get(h.kind, (1, 1, 1, 1)) if h is not None else (0, 0, 0, 0)
        p = pose_msg(Pose2D(h.x_m, h.y_m, 0.0)) if h is not None else pose_msg(Pose2D(0, 0, 0))
        p.position.z = z
        return M(
            header=header(t_s, MAP),
            ns=ns,
            id=k,
            type=mtype,
            action=MARKER_DELETEALL if h is None else MARKER_ADD,
            pose=p,
            scale=V(x=scale[0], y=scale[1], z=scale[2]),
            color=C(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            lifetime=dur,
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=header(t_s, MAP), format="", data=np.zeros(0, np.uint8)
            ),
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False,
        )

    markers = [marker(0, "hazards", MARKER_CUBE, None, 0.0, (0, 0, 0))]
    for k, h in enumerate(hazards):
        d = 1.0 if h.kind == "smoke" else 0.4
        markers.append(marker(2 * k + 1, "hazards", MARKER_CYLINDER, h, 0.5, (d, d, 1.0)))
        markers.append(marker(2 * k + 2, "labels", MARKER_TEXT, h, 1.3, (0, 0, 0.25), f"{h.kind} ({h.views} views)"))
    return T["visualization_msgs/msg/MarkerArray"](markers=markers)


def hazards_from(msg: Any) -> list[tuple[str, float, float]]:
    out = []
    for m in msg.markers:
        if m.ns == "labels" and m.action == 0:
            out.append((m.text.split(" ")[0], float(m.pose.position.x), float(m.pose.position.y)))
    return out


def image_msg(image: Image) -> Any:
    """sensor_msgs/Image, rgb8."""
    h, w = image.rgb.shape[:2]
    return T["sensor_msgs/msg/Image"](
        header=header(image.stamp_s, image.frame_id), height=h, width=w, encoding="rgb8", is_bigendian=0,
        step=3 * w, data=np.ascontiguousarray(image.rgb).reshape(-1),
    )  # fmt: skip


def raw_image_from(msg: Any, hfov_rad: float) -> Image:
    """An rgb8 or bgr8 sensor_msgs/Image (ValueError for another encoding or a size that does not add up)."""
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding).lower()
    data = np.asarray(msg.data, dtype=np.uint8)
    if enc not in ("rgb8", "bgr8") or data.size != h * int(msg.step) or int(msg.step) < 3 * w:
        raise ValueError(f"image {w} x {h} {enc!r}, step {msg.step}, {data.size} bytes: not an rgb8 / bgr8 image")
    rgb = data.reshape(h, int(msg.step))[:, : 3 * w].reshape(h, w, 3)
    rgb = rgb[..., ::-1] if enc == "bgr8" else rgb
    return Image(time_s(msg.header.stamp), np.ascontiguousarray(rgb), hfov_rad, msg.header.frame_id or CAMERA)


def depth_msg(depth: DepthImage) -> Any:
    """sensor_msgs/Image, 32FC1 metres (REP 118: +inf where nothing is in range)."""
    h, w = depth.depth_m.shape
    data = np.ascontiguousarray(depth.depth_m, dtype="<f4").view(np.uint8).reshape(-1)
    return T["sensor_msgs/msg/Image"](
        header=header(depth.stamp_s, depth.frame_id), height=h, width=w, encoding="32FC1", is_bigendian=0,
        step=4 * w, data=data,
    )  # fmt: skip


def depth_from(msg: Any, hfov_rad: float) -> DepthImage:
    """A 32FC1 (metres) or 16UC1 (millimetres, 0 = none) depth image (REP 118)."""
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding).upper()
    data = np.asarray(msg.data, dtype=np.uint8)
    if enc == "32FC1" and data.size == 4 * h * w:
        d = data.view("<f4").reshape(h, w).astype(np.float32)
    elif enc == "16UC1" and data.size == 2 * h * w:
        mm = data.view("<u2").reshape(h, w)
        d = np.where(mm == 0, np.inf, mm / 1000.0).astype(np.float32)
    else:
        raise ValueError(f"depth image {w} x {h} {enc!r}, {data.size} bytes: not 32FC1 or 16UC1")
    return DepthImage(time_s(msg.header.stamp), d, hfov_rad, msg.header.frame_id or CAMERA)


def twist_from(msg: Any) -> Twist:
    """geometry_msgs/Twist or TwistStamped."""
    t = msg.twist if hasattr(msg, "twist") else msg
    return Twist(float(t.linear.x), float(t.angular.z))


def twist_stamped_msg(t_s: float, cmd: Twist, frame: str = BASE) -> Any:
    return T["geometry_msgs/msg/TwistStamped"](header=header(t_s, frame), twist=twist_msg(cmd))


def clock_msg(t_s: float) -> Any:
    return T["rosgraph_msgs/msg/Clock"](clock=stamp(t_s))

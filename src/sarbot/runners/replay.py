"""Replay of a recorded ROS 2 bag through SLAM and perception, offline (``sarbot replay BAG``).

Needs /scan (sensor_msgs/LaserScan) and /odom (nav_msgs/Odometry); uses, when present, /tf_static (base_footprint
-> LiDAR and camera frames; identity otherwise), a sensor_msgs/CompressedImage camera topic with its CameraInfo
(horizontal FOV; 62 degrees otherwise), the first map -> odom transform on /tf (so the map frame matches the
recording's) and /ground_truth/odom (then the SLAM error is reported). There is no depth in a bag, so hazards are
ranged with the LiDAR. Writes the same map/trajectory outputs as a mission and a ``report.json``, and compares the
hazards with the last /hazards list the bag holds (the live run's), when there is one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sarbot.core.atomic import atomic_write_json
from sarbot.core.grid import write_map
from sarbot.core.messages import LaserScan, Odometry
from sarbot.core.trajectory import write_tum
from sarbot.core.transforms import Pose2D, pose2d_from_se3
from sarbot.io import rosmsg
from sarbot.io.bag import BagError, bag_topics, read_messages
from sarbot.mission.metrics import pose_errors
from sarbot.perception.node import DetectionEvent, PerceptionNode, PerceptionParams
from sarbot.slam.config import SlamConfig
from sarbot.slam.node import SlamNode
from sarbot.slam.scan_filter import SpeckleParams, speckle_filter
from sarbot.viz.maps import draw_markers, draw_path, grid_image, save_png

REQUIRED = {"/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry"}
IMAGE_TYPE = "sensor_msgs/msg/CompressedImage"
DEFAULT_HFOV_RAD = math.radians(62.0)


def _check_topics(bag: Path) -> tuple[dict[str, tuple[str, int]], str | None]:
    topics = bag_topics(bag)
    missing = [f"{t} ({ty})" for t, ty in REQUIRED.items() if topics.get(t, ("", 0))[0] != ty]
    if missing:
        raise BagError(f"{bag}: missing topic(s) {', '.join(missing)}; it has {', '.join(sorted(topics)) or 'none'}")
    images = sorted(t for t, (ty, n) in topics.items() if ty == IMAGE_TYPE and n > 0)
    camera = (
        "/camera/image_raw/compressed" if "/camera/image_raw/compressed" in images else (images[0] if images else None)
    )
    return topics, camera


def odometry_at(before: Odometry | None, after: Odometry, t_s: float) -> Odometry:
    """Odometry at ``t_s`` interpolated between two messages (``after`` alone when there is none before)."""
    if before is None or after.stamp_s <= before.stamp_s or t_s >= after.stamp_s:
        return Odometry(t_s, after.pose, after.linear_mps, after.angular_radps)
    a = min(max((t_s - before.stamp_s) / (after.stamp_s - before.stamp_s), 0.0), 1.0)
    d = before.pose.between(after.pose)
    step = Pose2D(a * d.x, a * d.y, a * d.theta)
    return Odometry(t_s, before.pose.compose(step), after.linear_mps, after.angular_radps)


@dataclass
class _ReplayState:
    slam_config: SlamConfig
    base_T_scan: Pose2D
    slam: SlamNode | None = None
    odom: Odometry | None = None
    scan_odom: Odometry | None = None
    last_scan: LaserScan | None = None
    first_map_T_odom: Pose2D | None = None
    pending: list[LaserScan] = field(default_factory=list)
    estimate: list[tuple[float, Pose2D]] = field(default_factory=list)
    truth: dict[float, Pose2D] = field(default_factory=dict)
    recorded_hazards: list[tuple[str, float, float]] = field(default_factory=list)
    scans: int = 0
    frames: int = 0
    empty_scans: int = 0

    def process(self, scan: LaserScan, odom: Odometry) -> None:
        if self.slam is None:
            # the map frame of the recording: its first map -> odom applied to the first odometry pose
            start = (self.first_map_T_odom or Pose2D.identity()).compose(odom.pose)
            self.slam = SlamNode(self.slam_config, self.base_T_scan, start)
        self.slam.process(scan, odom)
        self.estimate.append((scan.stamp_s, self.slam.pose))
        self.scan_odom, self.last_scan = odom, scan
        self.scans += 1


def replay_bag(
    bag: Path,
    out_dir: Path,
    slam_config: SlamConfig | None = None,
    perception: bool = True,
    on_detection: Callable[[DetectionEvent], None] | None = None,
    on_progress: Callable[[float], None] | None = None,
    speckle: SpeckleParams | None = None,
) -> dict[str, Any]:
    """``speckle``: the scan filter a mission puts before its stack (``sarbot replay`` passes the mission
    default's), applied to the recorded sweeps (a bag holds the LiDAR's raw output)."""
    wall0 = time.perf_counter()
    topics, camera = _check_topics(bag)
    base_T_scan, base_T_cam = Pose2D.identity(), None
    for _topic, _, msg in read_messages(bag, ["/tf_static"]):
        for tf in msg.transforms:
            M = rosmsg.matrix_of(tf.transform)
            if tf.child_frame_id == rosmsg.SCAN or tf.child_frame_id.endswith("scan") or "laser" in tf.child_frame_id:
                base_T_scan = pose2d_from_se3(M)
            elif tf.child_frame_id == rosmsg.CAMERA or "optical" in tf.child_frame_id:
                base_T_cam = M
    if base_T_cam is None and camera is not None:
        # no mounting given: a forward-looking optical frame at the base (x right, y down, z forward)
        base_T_cam = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.2], [0, 0, 0, 1]], dtype=np.float64)
    wanted = ["/scan", "/odom", "/tf", "/ground_truth/odom", "/hazards", "/camera/camera_info"]
    if camera is not None and perception:
        wanted.append(camera)
    hfov = DEFAULT_HFOV_RAD
    node = (
        PerceptionNode(PerceptionParams(range_source="lidar"), base_T_cam, base_T_scan)
        if (camera is not None and perception and base_T_cam is not None)
        else None
    )
    st = _ReplayState(slam_config or SlamConfig(), base_T_scan)
    for topic, t, msg in read_messages(bag, wanted):
        try:
            if topic == "/odom":
                prev, st.odom = st.odom, rosmsg.odometry_from(msg)
                # a scan waits for the odometry message after it and takes the pose interpolated between the two
                # around it (message_filters' approximate-time pairing)
                while st.pending and st.pending[0].stamp_s <= st.odom.stamp_s + 1e-9:
                    scan = st.pending.pop(0)
                    st.process(scan, odometry_at(prev, st.odom, scan.stamp_s))
                    if on_progress is not None:
                        on_progress(t)
            elif topic == "/tf" and st.first_map_T_odom is None:
                for tf in msg.transforms:
                    if tf.header.frame_id == rosmsg.MAP and tf.child_frame_id == rosmsg.ODOM:
                        st.first_map_T_odom = pose2d_from_se3(rosmsg.matrix_of(tf.transform))
            elif topic == "/ground_truth/odom":
                g = rosmsg.odometry_from(msg)
                st.truth[round(g.stamp_s, 6)] = g.pose
            elif topic == "/hazards":
                st.recorded_hazards = rosmsg.hazards_from(msg)
            elif topic == "/camera/camera_info":
                hfov = rosmsg.hfov_from_camera_info(msg)
            elif topic == "/scan":
                sweep = rosmsg.laserscan_from(msg)
                if sweep.ranges_m.size == 0:
                    st.empty_scans += 1  # nothing to match or map; counted in the report
                    continue
                if sweep.stamp_s <= 0.0:  # a driver that leaves the header unstamped: the bag's log time
                    sweep = dataclasses.replace(sweep, stamp_s=t)
                st.pending.append(sweep if speckle is None else speckle_filter(sweep, speckle))
            elif topic == camera and node is not None and st.slam is not None and st.odom is not None:
                assert st.scan_odom is not None
                image = rosmsg.image_from(msg, hfov)
                pose = st.slam.pose.compose(st.scan_odom.pose.between(st.odom.pose))
                st.frames += 1
                for e in node.process(image, None, pose, st.last_scan, st.slam.anchor(pose)):
                    if on_detection is not None:
                        on_detection(e)
        except ValueError as exc:  # a message no robot could have sent: named, never a traceback
            raise BagError(f"{bag}: {topic} message at {t:.3f} s: {exc}") from None
    if st.odom is not None:
        for scan in st.pending:  # scans after the last odometry message
            st.process(scan, odometry_at(st.odom, st.odom, scan.stamp_s))
    slam, estimate, truth, recorded_hazards = st.slam, st.estimate, st.truth, st.recorded_hazards
    scans, frames = st.scans, st.frames
    if slam is None:
        raise BagError(f"{bag}: no scan arrived after an odometry message; nothing to replay")
    out_dir.mkdir(parents=True, exist_ok=True)
    grid = slam.map(fresh=True)
    write_map(grid, out_dir / "map.pgm")
    write_tum(out_dir / "trajectory.tum", [t for t, _ in estimate], [p for _, p in estimate])
    if node is not None:
        node.reanchor(slam.resolver())
    hazards = node.hazards() if node is not None else []
    img = grid_image(grid, 2)
    draw_path(img, grid, 2, [(p.x, p.y) for _, p in estimate], (200, 40, 40), 1)
    for h in hazards:
        draw_markers(img, grid, 2, [(h.x_m, h.y_m)], (255, 100, 0) if h.kind != "victim" else (40, 60, 255))
    save_png(out_dir / "map.png", img)
    paired = [(p, truth[round(t, 6)]) for t, p in estimate if round(t, 6) in truth]
    err = pose_errors([a for a, _ in paired], [b for _, b in paired]) if paired else np.zeros(0)

    def nearest_recorded(kind: str, x: float, y: float) -> float | None:
        d = [math.hypot(x - rx, y - ry) for k, rx, ry in recorded_hazards if k == kind]
        return round(min(d), 4) if d else None

    report = {
        "bag": str(bag),
        "topics": {k: {"type": v[0], "count": v[1]} for k, v in sorted(topics.items())},
        "camera_topic": camera,
        "scans": scans,
        "empty_scans": st.empty_scans,
        "camera_frames": frames,
        "wall_time_s": round(time.perf_counter() - wall0, 2),
        "slam": {
            "keyframes": len(slam.keyframes),
            "loop_closures": slam.loop_closures,
            "mean_match_score": round(slam.mean_match_score, 4),
            "ate_mean_m": round(float(err.mean()), 4) if err.size else None,
            "ate_max_m": round(float(err.max()), 4) if err.size else None,
        },
        "hazards": [
            {
                "kind": h.kind,
                "x": round(h.x_m, 4),
                "y": round(h.y_m, 4),
                "views": h.views,
                "distance_to_recorded_m": nearest_recorded(h.kind, h.x_m, h.y_m),
            }
            for h in hazards
        ],
        "recorded_hazards": [{"kind": k, "x": round(x, 4), "y": round(y, 4)} for k, x, y in recorded_hazards],
    }
    atomic_write_json(out_dir / "report.json", report)
    return report

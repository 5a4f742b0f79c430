"""Taps on a running mission: its state as ROS 2 messages on the standard topics, for a bag, a live view, a video.

:class:`MissionTap` is called once per control period (the mission's ``on_tick``). It reads what the stack holds
(odometry, the scan and the SLAM pose at that scan, the map, the global plan, the command, the camera frame, the
fused hazards) plus the simulator's ground truth (as logged for the metrics) on its own topic, turns the new
parts into ROS messages and hands
them to every sink: ``emit(topic, time_s, message)``. Rates: /odom, /tf (odom -> base_footprint) and /cmd_vel
every period; /scan, /tf (map -> odom) and /ground_truth/odom per scan; /map every ``map_period_s``; /plan when
the plan changes; the camera per frame; /hazards when the list changes; /tf_static once. A team's robot K is
recorded under ``ns`` ``robot_K``: its topics as ``/robot_K/odom``..., its frames as ``robot_K/odom``,
``robot_K/base_footprint``... on the shared /tf and /tf_static (``map`` and ``world`` are the team's).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any, Protocol

from sarbot.core.messages import Odometry
from sarbot.core.transforms import Pose2D
from sarbot.io import rosmsg

if TYPE_CHECKING:
    from sarbot.mission.runner import Mission


class Sink(Protocol):
    def emit(self, topic: str, t_s: float, msg: Any) -> None: ...

    def close(self, complete: bool = True) -> None: ...


class BagSink:
    """Writes every emitted message into a rosbag2 (MCAP) folder."""

    def __init__(self, path: Any, topics: dict[str, str] | None = None) -> None:
        from sarbot.io.bag import BagWriter

        self.writer = BagWriter(path, topics)

    def emit(self, topic: str, t_s: float, msg: Any) -> None:
        self.writer.write(topic, t_s, msg)

    def close(self, complete: bool = True) -> None:
        self.where = self.writer.close(complete)


class MissionTap:
    def __init__(self, sinks: list[Sink], map_period_s: float = 2.0, ns: str = "") -> None:
        self.sinks = sinks
        self.map_period_s = map_period_s
        self.ns = ns
        self._static_done = False
        self._last_scan = -1.0
        self._last_tick = -1.0
        self._last_image = -1.0
        self._next_map = 0.0
        self._plan_id: int | None = None
        self._hazard_key: tuple[Any, ...] = ()

    def _emit(self, topic: str, t_s: float, msg: Any) -> None:
        topic = f"/{self.ns}{topic}" if self.ns and topic not in ("/tf", "/tf_static") else topic
        for s in self.sinks:
            s.emit(topic, t_s, msg)

    def _frame(self, frame: str) -> str:
        """A robot's own frame in its namespace; the map and the world are shared."""
        return f"{self.ns}/{frame}" if self.ns and frame not in (rosmsg.MAP, rosmsg.WORLD) else frame

    def __call__(self, mission: Mission) -> None:
        robot = mission.robot
        t = robot.time_s
        base, odom = self._frame(rosmsg.BASE), self._frame(rosmsg.ODOM)
        if not self._static_done:
            self._static_done = True
            self._emit(
                "/tf_static",
                t,
                rosmsg.tf_message(
                    [
                        rosmsg.transform_msg(t, base, self._frame(rosmsg.SCAN), robot.base_T_scan),
                        rosmsg.transform_msg(t, base, self._frame(rosmsg.CAMERA), robot.base_T_camera),
                    ]
                ),
            )
        obs = robot.observe()
        tfs = []
        if t > self._last_tick:  # once per control period (finish() may come in the same period)
            self._last_tick = t
            self._emit("/odom", t, rosmsg.odometry_msg(obs.odometry, odom, base))
            self._emit("/cmd_vel", t, rosmsg.twist_msg(mission.last_cmd))
            tfs.append(rosmsg.transform_msg(t, odom, base, rosmsg.se3_of_pose2d(obs.odometry.pose)))
        if mission.last_scan is not None and mission.last_scan[0].stamp_s > self._last_scan:
            scan, scan_odom = mission.last_scan
            ts = self._last_scan = scan.stamp_s
            self._emit("/scan", ts, rosmsg.laserscan_msg(replace(scan, frame_id=self._frame(scan.frame_id))))
            # map -> odom: the SLAM pose of that scan times the inverse of its odometry pose (REP 105)
            map_T_odom: Pose2D = mission.slam.pose.compose(scan_odom.pose.inverse())
            tfs.append(rosmsg.transform_msg(ts, rosmsg.MAP, odom, rosmsg.se3_of_pose2d(map_T_odom)))
            if mission.log.truth and mission.log.truth[-1][0] == ts:
                truth = Odometry(ts, mission.log.truth[-1][1], scan_odom.linear_mps, scan_odom.angular_radps)
                self._emit("/ground_truth/odom", ts, rosmsg.odometry_msg(truth, rosmsg.WORLD, base))
        if tfs:
            self._emit("/tf", t, rosmsg.tf_message(tfs))
        if mission.grid is not None and t >= self._next_map - 1e-9:
            self._next_map = t + self.map_period_s
            self._emit("/map", t, rosmsg.occupancy_grid_msg(t, mission.grid))
        path = mission.nav.path
        if path is not None and id(path) != self._plan_id:
            self._plan_id = id(path)
            self._emit("/plan", t, rosmsg.path_msg(t, path.points_xy))
        img = mission.last_image
        if img is not None and img.stamp_s > self._last_image:
            self._last_image = img.stamp_s
            cam = self._frame(img.frame_id)
            self._emit(
                "/camera/image_raw/compressed", img.stamp_s, rosmsg.compressed_image_msg(replace(img, frame_id=cam))
            )
            self._emit(
                "/camera/camera_info",
                img.stamp_s,
                rosmsg.camera_info_msg(img.stamp_s, img.width_px, img.height_px, img.hfov_rad, cam),
            )
        if mission.perception is not None:
            hz = mission.perception.hazards()
            key = tuple((h.kind, round(h.x_m, 3), round(h.y_m, 3), h.views) for h in hz)
            if key != self._hazard_key:
                self._hazard_key = key
                self._emit("/hazards", t, rosmsg.hazard_markers(t, hz))

    def finish(self, mission: Mission) -> None:
        """Record the final state (the map now, whatever its period)."""
        self._next_map = 0.0
        self(mission)

    def close(self, complete: bool = True) -> None:
        for s in self.sinks:
            s.close(complete)

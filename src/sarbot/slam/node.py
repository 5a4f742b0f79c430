"""``SlamNode``: the graph SLAM front and back end on any robot (Karto / SLAM Toolbox structure).

Per scan: predict from odometry -> (at keyframes) match against the local map of recent keyframes -> add the node
with its odometry and scan-match edges -> look for a loop closure among older nodes near the pose -> optimise the
graph -> update the map (integrate the scan, or rebuild from the optimised keyframes after a closure).

Odometry noise: wheel odometry's model (SD growing with distance and turn), or, with a gyro's heading
(``gyro_bias_memory_s`` > 0), a heading SD set by how well the gyro's bias is known (slam/heading_bias.py); a
scan-match edge, the posterior given the odometry, is never looser in heading than the odometry alone.

Heading: keyframes whose scans show walls at right angles measure their heading against the building's wall
axes, a graph variable corrected once the gyro's bias is known (slam/manhattan.py, docs/slam.md).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.grid import OccupancyGrid
from sarbot.core.messages import LaserScan, Odometry, PoseAnchor
from sarbot.core.transforms import Pose2D
from sarbot.slam.config import SlamConfig
from sarbot.slam.graph import PoseGraph
from sarbot.slam.grid_map import LogOddsMap
from sarbot.slam.heading_bias import HeadingBiasEstimator
from sarbot.slam.loop_closure import LoopCloser
from sarbot.slam.manhattan import WallAxes
from sarbot.slam.map_patch import LocalRebuild, plan_local_rebuild
from sarbot.slam.matcher import MatchResult, likelihood_field, match
from sarbot.slam.odometry_scale import OdometryDistanceScale, OdometryNoiseScale, scan_only_innovation

FloatArray = npt.NDArray[np.float64]


@dataclass(slots=True)
class Keyframe:
    stamp_s: float
    points_base: FloatArray  # matching points in base_footprint (Nx2)
    angles_rad: FloatArray  # beam angles in base_footprint
    ranges_m: npt.NDArray[np.float32]
    travelled_m: float  # path length from the start to this keyframe (odometry)


def _rotate_cov(cov: FloatArray, theta: float) -> FloatArray:
    """Covariance of a world-frame pose error expressed in a frame rotated by ``theta``."""
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(R @ cov @ R.T, dtype=np.float64)


class SlamNode:
    """Feed it scans with odometry; read the map-frame pose, the map and the graph."""

    def __init__(
        self, config: SlamConfig | None = None, base_T_scan: Pose2D | None = None, start: Pose2D | None = None
    ) -> None:
        self.config = config or SlamConfig()
        self.base_T_scan = base_T_scan or Pose2D.identity()
        self._start = start or Pose2D.identity()
        self.graph = PoseGraph(self.config.loop_kernel_scale)
        self.keyframes: list[Keyframe] = []
        self._map = LogOddsMap(self.config.resolution_m)
        self._map_dirty = False
        self._rebuilt_at = 0  # keyframe count at the last map rebuild
        # running on a second thread: the thread, its result box, the keyframe count of its snapshot, its plan
        self._rebuild: tuple[threading.Thread, list[LogOddsMap], int, LocalRebuild | None] | None = None
        self._in_map: list[tuple[float, float, float] | None] = []  # each keyframe's sensor pose in the map
        self.local_rebuilds = 0
        self._from_snapshot = False  # the map came from a rebuild on the second thread (poses of its snapshot)
        self._cpu_box: list[float] = []  # CPU seconds of each rebuild on the second thread
        self.rebuilds = 0
        self._pose = self._start
        self._last_kf_odom: Pose2D | None = None
        self._last_odom: Pose2D | None = None
        self._last_kf_stamp = 0.0
        self._odom_heading = 0.0  # unwrapped odometry heading at the last keyframe (sum of raw increments)
        self.heading_bias = HeadingBiasEstimator(
            self.config.heading_bias_noise_rad, math.radians(self.config.heading_bias_prior_sd_dps)
        )
        self._travelled_m = 0.0
        self._delta = Pose2D.identity()
        self.scans_processed = 0
        self.matches = 0
        self._score_sum = 0.0
        self._recent_scores: deque[float] = deque(maxlen=100)
        self.rejected_matches = 0
        self.loops = LoopCloser(self)
        self.odometry_scale = OdometryNoiseScale()
        self.distance_scale = OdometryDistanceScale(self.config.odometry_distance_prior_sd)
        self.walls = WallAxes(self.config, self.graph, self.heading_bias.restart)
        self._bias_turn_rad = 0.0  # the bias estimate's turn taken off the odometry so far
        self._start_stamp = 0.0
        self._heading_measured = False  # the last keyframe got a heading measurement from the walls

    # --- read side ----------------------------------------------------------------------------------------------
    @property
    def pose(self) -> Pose2D:
        """Latest estimate of base_footprint in the map frame."""
        return self._pose

    @property
    def loop_closures(self) -> int:
        return self.graph.loop_closures()

    @property
    def median_match_score(self) -> float:
        """Median score of the last 100 local matches (1 before any)."""
        return float(np.median(np.asarray(self._recent_scores))) if self._recent_scores else 1.0

    @property
    def rejected_closures(self) -> int:
        return self.loops.rejected

    @property
    def unconfirmed_closures(self) -> int:
        return self.loops.unconfirmed

    @property
    def mean_match_score(self) -> float:
        return self._score_sum / self.matches if self.matches else 0.0

    def keyframe_poses(self) -> list[Pose2D]:
        """Every keyframe's current (optimised) pose."""
        self.graph.refresh()
        return self.graph.poses

    def anchor(self, pose: Pose2D) -> PoseAnchor | None:
        """``pose`` (a map-frame pose near the latest estimate) held relative to the latest keyframe."""
        if not len(self.graph):
            return None
        k = len(self.graph) - 1
        return PoseAnchor(k, self.graph.pose(k).between(pose))

    def resolver(self) -> Callable[[PoseAnchor], Pose2D]:
        """Where anchored poses lie now, on the graph's current (optimised) keyframe poses."""
        poses = self.keyframe_poses()
        return lambda a: poses[a.keyframe].compose(a.offset)

    def map(self, fresh: bool = False) -> OccupancyGrid:
        """The occupancy grid, rebuilt from the optimised keyframes when a loop closure moved them: at once, or
        (``map_rebuild_min_keyframes``) once that many keyframes have come since the last rebuild, new scans
        going into the old map meanwhile; ``fresh`` rebuilds now (the final map)."""
        self._take_rebuild()
        due = len(self.keyframes) - self._rebuilt_at >= self.config.map_rebuild_min_keyframes
        if fresh and (self._map_dirty or self._from_snapshot):
            self._rebuild_map(whole=True)  # the final map: every keyframe at its final pose
        elif self._map_dirty and due:
            if self.config.map_rebuild_async:
                self._start_rebuild()
            else:
                self._rebuild_map()
        return self._map.to_grid()

    @property
    def thread_cpu_s(self) -> float:
        """CPU seconds spent on the second thread (map rebuilds), which the caller's own clock does not see."""
        return float(sum(self._cpu_box))

    # --- write side ---------------------------------------------------------------------------------------------
    def process(self, scan: LaserScan, odom: Odometry) -> Pose2D:
        """One scan with the odometry at its time; returns the map-frame pose."""
        self.scans_processed += 1
        cfg = self.config
        if self._last_odom is not None:
            self._travelled_m += self._last_odom.distance_to(odom.pose)
        self._last_odom = odom.pose
        if not self.keyframes:
            self.config = self.config.for_sensor(scan.range_max_m, int(scan.ranges_m.size))
            self.walls.config = self.config
            self._add_keyframe(scan, self._start, None, None)
            self._last_kf_odom, self._last_kf_stamp = odom.pose, scan.stamp_s
            self.heading_bias.add(0, scan.stamp_s, 0.0, anchored=True)  # the start pose is given
            self._start_stamp = scan.stamp_s
            self._pose = self._start
            return self._pose
        assert self._last_kf_odom is not None
        raw = self._last_kf_odom.between(odom.pose)
        delta = raw
        if cfg.odometry_distance_estimation:
            k = self.distance_scale.factor
            delta = Pose2D(raw.x / k, raw.y / k, raw.theta)
        if cfg.heading_bias_estimation:
            bias_turn = self.heading_bias.bias_radps * (scan.stamp_s - self._last_kf_stamp)
            delta = Pose2D(delta.x, delta.y, raw.theta - bias_turn)
        last = self.graph.pose(len(self.graph) - 1)
        predicted = last.compose(delta)
        if math.hypot(delta.x, delta.y) < cfg.keyframe_distance_m and abs(delta.theta) < cfg.keyframe_angle_rad:
            self._pose = predicted
            return predicted
        angles, ranges = self._beams(scan)
        points = self._points(angles, ranges)
        self._delta = delta
        result = self._match_local(points, predicted)
        pose = result.pose if result is not None else predicted
        self._add_keyframe(scan, pose, delta, result)
        self._last_kf_odom, self._last_kf_stamp = odom.pose, scan.stamp_s
        self._odom_heading += raw.theta
        self._bias_turn_rad += raw.theta - delta.theta
        anchored = result is not None or self._heading_measured
        self.heading_bias.add(len(self.keyframes) - 1, scan.stamp_s, self._odom_heading, anchored=anchored)
        if cfg.heading_bias_estimation:
            self.heading_bias.update(self.graph.xyt()[:, 2])
            self.walls.correct(self.heading_bias.bias_radps, self.heading_bias.bias_sd_radps, self._start_stamp)
        self._pose = self.graph.pose(len(self.graph) - 1)
        return self._pose

    # --- steps ------------------------------------------------------------------------------------------------
    def _beams(self, scan: LaserScan) -> tuple[FloatArray, FloatArray]:
        """Beam angles and ranges in base_footprint (the scan's mounting yaw applied)."""
        return scan.angles_rad + self.base_T_scan.theta, scan.ranges_m

    def _points(self, angles: FloatArray, ranges: FloatArray) -> FloatArray:
        cfg = self.config
        ok = np.isfinite(ranges) & (ranges <= min(cfg.match_range_m, cfg.max_range_m)) & (ranges > 0)
        a, r = angles[ok], ranges[ok]
        if a.size > cfg.match_points:
            keep = np.linspace(0, a.size - 1, cfg.match_points).astype(np.int64)
            a, r = a[keep], r[keep]
        # the angles already include the mount's yaw: only its translation is left to apply
        return np.stack([r * np.cos(a) + self.base_T_scan.x, r * np.sin(a) + self.base_T_scan.y], axis=1)

    def reference_points(self, indices: range | list[int]) -> FloatArray:
        pose = self.graph.pose
        chunks = [
            pose(k).transform_points(self.keyframes[k].points_base)
            for k in indices
            if len(self.keyframes[k].points_base)
        ]
        return np.concatenate(chunks) if chunks else np.zeros((0, 2))

    def _match_local(self, points: FloatArray, predicted: Pose2D) -> MatchResult | None:
        cfg = self.config
        n = len(self.keyframes)
        recent = list(range(max(0, n - cfg.local_map_keyframes), n))
        # older keyframes near the predicted pose join the local map: back in known space the scan is matched
        # against the map made there (scan-to-map), which keeps drift from building up between loop closures
        near = self._nearby_keyframes(predicted, recent[0] if recent else n, cfg.nearby_keyframes)
        ref = self.reference_points(near + recent)
        if len(points) < cfg.min_match_points or len(ref) < cfg.min_match_points:
            return None
        cov = self._odometry_covariance(self._delta)
        omega = np.asarray(np.linalg.inv(cov), dtype=np.float64)
        window_xy, window_theta = self._search_window(cov)
        half = cfg.match_range_m + window_xy + 0.5
        field = likelihood_field(ref, (predicted.x, predicted.y), half, cfg.resolution_m, cfg.field_sigma_m)
        result = match(
            field,
            points,
            predicted,
            window_xy,
            window_theta,
            prior_information=omega,
            point_sigma_m=cfg.point_sigma_m,
            point_correlation=cfg.point_correlation,
        )
        if result.score < cfg.min_match_score:
            self.rejected_matches += 1
            return None
        self.matches += 1
        self._score_sum += result.score
        self._recent_scores.append(result.score)
        if cfg.odometry_noise_adaptation or cfg.odometry_distance_estimation:
            self._learn_odometry(result, predicted, omega)
        return result

    def _learn_odometry(self, result: MatchResult, predicted: Pose2D, omega: FloatArray) -> None:
        """What one match (the posterior given the odometry's prediction, whose information is ``omega``) tells of
        the odometry: its noise (odometry_scale) and its distance scale."""
        cfg = self.config
        d = np.array(
            [
                result.pose.x - predicted.x,
                result.pose.y - predicted.y,
                math.remainder(result.pose.theta - predicted.theta, 2 * math.pi),
            ]
        )
        info = np.asarray(np.linalg.inv(result.covariance), dtype=np.float64)
        if cfg.odometry_noise_adaptation:
            self.odometry_scale.add(d, info, omega, self._odometry_model(self._delta))
        if not cfg.odometry_distance_estimation:
            return
        innovation = scan_only_innovation(d, info, omega)
        if innovation is None:
            return
        last = self.graph.pose(len(self.graph) - 1)
        predicted_xy = np.array([predicted.x - last.x, predicted.y - last.y])
        # the step as the odometry measured it (the scale not applied) and as the scan alone did
        self.distance_scale.add(
            predicted_xy * self.distance_scale.factor,
            predicted_xy + innovation[0][:2],
            innovation[1][:2, :2],
            float(self._odometry_covariance(self._delta)[0, 0]),  # with the noise factors this match updated
            self._delta.theta,
        )

    def _search_window(self, cov: FloatArray) -> tuple[float, float]:
        """The match's half-window (m, rad): the configured one, grown to three SDs of the odometry's step as the
        scans measured its noise (``cov``), up to the configured maximum."""
        cfg = self.config
        xy = min(max(cfg.window_xy_m, 3.0 * math.sqrt(max(cov[0, 0], cov[1, 1]))), cfg.window_max_xy_m)
        theta = min(max(cfg.window_theta_rad, 3.0 * math.sqrt(cov[2, 2])), cfg.window_max_theta_rad)
        return xy, theta

    def _nearby_keyframes(self, pose: Pose2D, before: int, count: int) -> list[int]:
        """Up to ``count`` keyframes older than index ``before`` within the matching range of ``pose``."""
        if count <= 0 or before <= 0:
            return []
        xy = self.graph.xyt()[:before, :2]
        d = np.hypot(xy[:, 0] - pose.x, xy[:, 1] - pose.y)
        idx = np.flatnonzero(d < self.config.match_range_m)
        if len(idx) > count:
            idx = idx[np.argsort(d[idx], kind="stable")[:count]]
        return sorted(int(k) for k in idx)

    def _odometry_covariance(self, delta: Pose2D) -> FloatArray:
        """The odometry model's covariance of a step, widened by what the scans measured of its real noise."""
        return self.odometry_scale.scale(self._odometry_model(delta))

    def _odometry_model(self, delta: Pose2D) -> FloatArray:
        cfg = self.config
        d = math.hypot(delta.x, delta.y)
        sxy = cfg.odom_trans_frac * d + cfg.odom_trans_per_rad * abs(delta.theta) + cfg.odom_sigma_floor_xy_m
        if cfg.gyro_bias_memory_s > 0 and cfg.heading_bias_estimation:
            known = self.heading_bias.bias_sd_radps * cfg.gyro_bias_memory_s
            sth = cfg.odom_rot_frac * abs(delta.theta) + cfg.gyro_sigma_floor_rad + known
        else:
            sth = cfg.odom_rot_frac * abs(delta.theta) + cfg.odom_rot_per_m * d + cfg.odom_sigma_floor_theta_rad
        return np.diag([sxy**2, sxy**2, sth**2])

    def _no_looser_than(self, cov: FloatArray, delta: Pose2D) -> FloatArray:
        """The match's edge covariance with its heading variance capped at the odometry's: the match is the
        posterior given the odometry, so its heading knows at least what the odometry's does (the floor added to a
        match would otherwise make matched stretches softer in heading than unmatched ones with a gyro's heading,
        and loop corrections bend the map there)."""
        odom = self._odometry_covariance(delta)[2, 2]
        if cov[2, 2] <= odom:
            return cov
        scale = np.array([1.0, 1.0, math.sqrt(odom / cov[2, 2])])
        return np.asarray(cov * np.outer(scale, scale), dtype=np.float64)

    def match_covariance(self, cov: FloatArray, frame_theta: float) -> FloatArray:
        cfg = self.config
        floor = np.diag([cfg.match_sigma_floor_xy_m**2] * 2 + [cfg.match_sigma_floor_theta_rad**2])
        return _rotate_cov(cov, frame_theta) + floor

    def _add_keyframe(self, scan: LaserScan, pose: Pose2D, delta: Pose2D | None, result: MatchResult | None) -> None:
        angles, ranges = self._beams(scan)
        kf = Keyframe(scan.stamp_s, self._points(angles, ranges), angles, ranges.astype(np.float32), self._travelled_m)
        k = self.graph.add_node(pose)
        self.keyframes.append(kf)
        closed = False
        if k > 0:
            assert delta is not None
            prev = self.graph.pose(k - 1)
            if result is not None:
                # the match is the posterior given odometry (its prior): one edge carries both
                cov = self.match_covariance(result.covariance, prev.theta)
                self.graph.add_edge("scan_match", k - 1, k, prev.between(pose), self._no_looser_than(cov, delta))
            else:
                self.graph.add_edge("odometry", k - 1, k, delta, self._odometry_covariance(delta))
        self._heading_measured = self.walls.measure(k, pose, kf.points_base, kf.stamp_s, self._bias_turn_rad)
        # refresh only the local map's poses: older ones barely move without a loop closure
        self.graph.optimize(refresh_last=self.config.local_map_keyframes + 1)
        if k > 0:
            closed = self.loops.try_close(k, self.graph.pose(k))
            if closed:
                self.graph.optimize(extra_iterations=3)
        if closed:
            self._map_dirty = True
        if not self._map_dirty or self.config.map_rebuild_min_keyframes > 0:
            self._integrate(k)

    def _integrate(self, k: int, pose: Pose2D | None = None, into: LogOddsMap | None = None) -> None:
        """Keyframe ``k`` into the map (or ``into``) at its current sensor pose (or ``pose``)."""
        cfg = self.config
        kf = self.keyframes[k]
        sensor = self._sensor_pose(k) if pose is None else pose
        target = self._map if into is None else into
        ranges = kf.ranges_m.astype(np.float64)
        target.integrate(sensor, kf.angles_rad, ranges, cfg.max_range_m, cfg.free_range_m, cfg.no_return)
        if into is None:
            self._record(k, sensor)

    def _record(self, k: int, sensor: Pose2D) -> None:
        while len(self._in_map) <= k:
            self._in_map.append(None)
        self._in_map[k] = (sensor.x, sensor.y, sensor.theta)

    def _sensor_pose(self, k: int) -> Pose2D:
        return self.graph.pose(k).compose(Pose2D(self.base_T_scan.x, self.base_T_scan.y, 0.0))

    def _build(self, sensors: list[Pose2D], keyframes: list[Keyframe]) -> LogOddsMap:
        """A fresh map from keyframes seen from sensor poses (touches nothing else: safe on a second thread)."""
        cfg = self.config
        out = LogOddsMap(cfg.resolution_m)
        for sensor, kf in zip(sensors, keyframes, strict=True):
            ranges = kf.ranges_m.astype(np.float64)
            out.integrate(sensor, kf.angles_rad, ranges, cfg.max_range_m, cfg.free_range_m, cfg.no_return)
        return out

    def _snapshot(self, whole: bool) -> tuple[list[Pose2D], list[Keyframe], LocalRebuild | None]:
        """What a rebuild integrates: every keyframe at its optimised sensor pose, or (a local rebuild, unless
        ``whole``) the keyframes of the tiles that moved (slam/map_patch.py); marks the map rebuilt."""
        self.graph.refresh()
        n = len(self.keyframes)
        self._map_dirty = False
        self._rebuilt_at = n
        self.rebuilds += 1
        sensors = [self._sensor_pose(k) for k in range(n)]
        plan = None if whole else self._plan(sensors)
        if plan is None:
            for k, sensor in enumerate(sensors):
                self._record(k, sensor)
            return sensors, self.keyframes[:n], None
        self.local_rebuilds += 1
        for k in plan.indices.tolist():
            x, y, th = plan.poses[k]
            self._record(k, Pose2D(float(x), float(y), float(th)))
        keyframes = [self.keyframes[k] for k in plan.indices.tolist()]
        return [Pose2D(*(float(v) for v in plan.poses[k])) for k in plan.indices.tolist()], keyframes, plan

    def _plan(self, sensors: list[Pose2D]) -> LocalRebuild | None:
        cfg = self.config
        held = self._in_map[: len(sensors)]
        if not cfg.map_rebuild_local or len(held) < len(sensors) or any(p is None for p in held):
            return None
        reach = max(cfg.max_range_m, cfg.free_range_m) + cfg.resolution_m
        return plan_local_rebuild(
            np.array(held, dtype=np.float64),
            np.array([(p.x, p.y, p.theta) for p in sensors], dtype=np.float64),
            reach,
            cfg.resolution_m,
            cfg.map_rebuild_tolerance_cells * cfg.resolution_m,
        )

    def _rebuild_map(self, whole: bool = False) -> None:
        sensors, keyframes, plan = self._snapshot(whole)
        self._apply(self._build(sensors, keyframes), len(self.keyframes), plan)
        self._from_snapshot = False

    def _start_rebuild(self) -> None:
        sensors, keyframes, plan = self._snapshot(False)
        box: list[LogOddsMap] = []

        def work() -> None:
            t0 = time.thread_time()
            box.append(self._build(sensors, keyframes))
            self._cpu_box.append(time.thread_time() - t0)

        job = threading.Thread(target=work, daemon=True)
        job.start()
        self._rebuild = (job, box, len(self.keyframes), plan)

    def _take_rebuild(self) -> None:
        """Swap in the map rebuilt on the second thread, plus the keyframes that came since its snapshot."""
        if self._rebuild is None:
            return
        job, box, n, plan = self._rebuild
        job.join()
        self._rebuild = None
        if not box:
            raise RuntimeError("the map rebuild failed on its thread")
        self._apply(box[0], n, plan)
        self._from_snapshot = True

    def _apply(self, built: LogOddsMap, n: int, plan: LocalRebuild | None) -> None:
        """A rebuild's map (the first ``n`` keyframes) takes the current one's place: whole, or its dirty tiles
        (the keyframes that came since its snapshot added in both, as they are in the current map)."""
        if plan is None:
            self._map = built
            for k in range(n, len(self.keyframes)):
                self._integrate(k)
            return
        if plan.tiles is None:
            return  # nothing moved
        for k in range(n, len(self.keyframes)):
            held = self._in_map[k] if k < len(self._in_map) else None
            if held is None:
                self._integrate(k)  # not yet in the map (a rebuild was due): in now, tiles first
            pose = self._in_map[k]
            assert pose is not None
            self._integrate(k, Pose2D(*pose), into=built)
        plan.tiles.paste(built, self._map)

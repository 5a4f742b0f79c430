"""The perception node: detect victims and fire in a camera frame, place each detection in the map frame, fuse
the views into hazards, and describe each detection event (the reference's DETECTION SUMMARY)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import DepthImage, Detection, Hazard, Image, LaserScan
from sarbot.core.transforms import Pose2D, wrap_angle
from sarbot.perception.detectors import BlobParams, detect_fire_hsv, detect_victims, fire_mask, victim_mask
from sarbot.perception.fusion import HazardTracker
from sarbot.perception.localize import (
    Estimate,
    RangeSource,
    depth_range,
    lidar_range,
    localize,
    localize_lidar,
    localize_reference,
)

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PerceptionParams:
    range_source: RangeSource = "depth"  # "depth" (LiDAR as fallback), "lidar", or "constant" (paper mode)
    constant_range_m: float = 2.0
    victim_radius_m: float = 0.3
    fire_half_size_m: float = 0.4
    min_area_px: int = 400
    max_range_m: float = 4.0  # farther detections are too uncertain to place
    edge_margin_px: int = 4  # blobs cut by the image border are skipped (their centroid is biased)
    gate_m: float = 0.8
    min_views: int = 2
    min_width_fraction: float = 0.6  # of the object's expected width in pixels at the measured range


@dataclass(frozen=True, slots=True)
class DetectionEvent:
    stamp_s: float
    detection: Detection
    estimate: Estimate
    robot_pose: Pose2D
    total_of_kind: int
    hazards: list[Hazard] = field(default_factory=list)


class PerceptionNode:
    def __init__(self, params: PerceptionParams, base_T_cam: FloatArray, base_T_scan: Pose2D) -> None:
        self.p = params
        self.base_T_cam = base_T_cam
        self.base_T_scan = base_T_scan
        self.tracker = HazardTracker(params.gate_m, params.min_views)
        self.frames = 0
        self.detections: dict[str, int] = {"fire": 0, "victim": 0, "smoke": 0}

    def process(
        self, image: Image, depth: DepthImage | None, pose: Pose2D, scan: LaserScan | None
    ) -> list[DetectionEvent]:
        self.frames += 1
        rgb = image.rgb
        blob = BlobParams(min_area_px=self.p.min_area_px)
        events = []
        for kind, dets, mask_fn, radius in (
            ("victim", detect_victims(rgb, blob, image.stamp_s), victim_mask, self.p.victim_radius_m),
            ("fire", detect_fire_hsv(rgb, blob, image.stamp_s), fire_mask, self.p.fire_half_size_m),
        ):
            if not dets:
                continue
            mask = mask_fn(rgb) > 0
            for det in dets:
                x0, _, x1, _ = det.box_px
                if x0 <= self.p.edge_margin_px or x1 >= image.width_px - self.p.edge_margin_px:
                    continue
                est = self._place(det, image, depth, mask, pose, scan, radius)
                if est is None or est.range_m > self.p.max_range_m:
                    continue
                self.detections[kind] += 1
                self.tracker.add(est, whole=self._whole(det, image, est, radius))
                events.append(DetectionEvent(image.stamp_s, det, est, pose, self.detections[kind]))
        if events:
            hz = self.tracker.hazards()
            events = [
                DetectionEvent(e.stamp_s, e.detection, e.estimate, e.robot_pose, e.total_of_kind, hz) for e in events
            ]
        return events

    def _place(
        self,
        det: Detection,
        image: Image,
        depth: DepthImage | None,
        mask: npt.NDArray[np.bool_],
        pose: Pose2D,
        scan: LaserScan | None,
        radius: float,
    ) -> Estimate | None:
        if det.kind == "fire":
            # the flame texture's bright bands are uneven across the face: the box's middle column is steadier
            x0, _, x1, _ = det.box_px
            det = Detection(
                det.kind, det.box_px, ((x0 + x1 - 1) / 2.0, det.centroid_px[1]), det.score, det.area_px, det.stamp_s
            )
        w, h, hfov = image.width_px, image.height_px, image.hfov_rad
        if self.p.range_source == "constant":
            return localize_reference(det, pose, w, hfov, self.p.constant_range_m)
        # round victims: their front (a low percentile); the fire's flat face: its middle (the median)
        pct = 10.0 if det.kind == "victim" else 50.0
        r = (
            depth_range(depth.depth_m, mask, det, pct)
            if (depth is not None and self.p.range_source == "depth")
            else None
        )
        if r is not None:
            return localize(det, pose, self.base_T_cam, w, h, hfov, r, True, radius, "depth")
        if scan is None:
            return None
        # LiDAR: the beam towards the object, seen from the LiDAR (not the camera: they sit 14 cm apart). The
        # camera ray gives the direction; a first range guess along it gives the point whose bearing from the
        # LiDAR picks the beam (one fixed-point step is enough at these distances).
        dx, dy = self._ray_dir_map(det, image, pose)
        cam = pose.compose(Pose2D(float(self.base_T_cam[0, 3]), float(self.base_T_cam[1, 3]), 0.0))
        lid = pose.compose(self.base_T_scan)
        guess = 2.0
        lr = None
        for _ in range(2):
            px, py = cam.x + guess * dx, cam.y + guess * dy
            b_scan = wrap_angle(math.atan2(py - lid.y, px - lid.x) - lid.theta)
            lr = lidar_range(scan, b_scan)
            if lr is None:
                return None
            guess = math.hypot(
                lid.x + lr * math.cos(lid.theta + b_scan) - cam.x, lid.y + lr * math.sin(lid.theta + b_scan) - cam.y
            )
        assert lr is not None
        e = localize_lidar(pose, self.base_T_scan, b_scan, lr, radius)
        return Estimate(det.kind, e.x_m, e.y_m, e.range_m, e.bearing_rad, "lidar")

    def _whole(self, det: Detection, image: Image, est: Estimate, radius: float) -> bool:
        """Is the blob about as wide as the object at that range? A sliver (a fire box half out of view, a victim
        behind a corner) has a biased centroid: the fusion uses such views only while it has no whole one."""
        if est.source == "constant" or radius <= 0:
            return True
        f = (image.width_px / 2.0) / math.tan(image.hfov_rad / 2.0)
        expected = f * 2.0 * radius / max(est.range_m, 0.1)
        return (det.box_px[2] - det.box_px[0]) >= self.p.min_width_fraction * expected

    def _ray_dir_map(self, det: Detection, image: Image, pose: Pose2D) -> tuple[float, float]:
        from sarbot.perception.localize import pixel_ray

        ray = pixel_ray(det.centroid_px[0], det.centroid_px[1], image.width_px, image.height_px, image.hfov_rad)
        d = self.base_T_cam[:3, :3] @ ray
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        return (c * d[0] - s * d[1], s * d[0] + c * d[1])

    def hazards(self) -> list[Hazard]:
        return self.tracker.hazards()


def summary_lines(e: DetectionEvent) -> list[str]:
    """The reference's DETECTION SUMMARY block for one event."""
    kind = e.detection.kind.upper()
    p = e.robot_pose
    lines = [
        "===== DETECTION SUMMARY =====",
        f"*** {kind} DETECTED! ***",
        f"Robot pose: X={p.x:.2f} Y={p.y:.2f} yaw={math.degrees(p.theta):.1f} deg",
        f"Estimated position: X={e.estimate.x_m:.2f} Y={e.estimate.y_m:.2f} "
        f"(range {e.estimate.range_m:.2f} m from {e.estimate.source})",
        f"Confidence: {e.detection.area_px} px",
        f"Total {e.detection.kind} detections: {e.total_of_kind}",
    ]
    for k in ("fire", "victim"):
        locs = [f"({h.x_m:.2f}, {h.y_m:.2f})" for h in e.hazards if h.kind == k]
        lines.append(f"{'Fire' if k == 'fire' else 'Human'} locations: {', '.join(locs) if locs else 'none yet'}")
    return lines

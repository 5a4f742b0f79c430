"""Heading from walls that meet at right angles (the Manhattan-world assumption: Coughlan & Yuille, "Manhattan
World", ICCV 1999; for range scans, the angle histograms of Weiss, Wetzler & von Puttkamer, "Keeping track of
position and orientation of moving indoor systems by correlation of range-finder scans", IROS 1994).

A scan's points, turned by a candidate heading into the map's wall axes, pile up on few lines of constant x and y
when the heading is right: the sharpness of the points' x and y histograms (the sum of squared bin counts, with
linear binning so that it changes smoothly with the angle) peaks there. :func:`axis_heading_offset` searches the
heading offsets within a small window around a predicted one for that peak; :class:`WallAxes` (used by
``SlamNode``) adds the result as a heading measurement when a long straight wall supports it, which keeps a gyro's
slowly drifting heading tied to the building's walls between loop closures. Buildings with walls at other angles
pass no such measurement: the peak must lie inside the window and stand out from the window's edges.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D
from sarbot.slam.config import SlamConfig
from sarbot.slam.graph import PoseGraph

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AxisFit:
    offset_rad: float  # heading correction: the points line up with the axes when turned by (predicted + offset)
    wall_points: float  # points on the fullest line (x or y; three bins wide), at the peak: the fit's support
    contrast: float  # peak sharpness over the larger of the window's two edge values (1: no peak)


def sharpness(points_xy: FloatArray, angles_rad: FloatArray, bin_m: float) -> FloatArray:
    """Per angle: sum over the x and the y histogram of squared (linearly binned) counts of the points turned by
    that angle; and the most points in three adjacent bins of either histogram (the longest line)."""
    c, s = np.cos(angles_rad)[:, None], np.sin(angles_rad)[:, None]
    x, y = points_xy[None, :, 0], points_xy[None, :, 1]
    out = np.zeros((2, len(angles_rad)))
    for u in (c * x - s * y, s * x + c * y):
        f = u / bin_m
        lo = np.floor(f)
        w = f - lo
        lo = lo.astype(np.int64)
        lo -= lo.min(axis=1, keepdims=True)
        n = int(lo.max()) + 2
        rows = np.arange(len(angles_rad))[:, None] * n
        hist = np.bincount((rows + lo).ravel(), (1 - w).ravel(), len(angles_rad) * n)
        hist += np.bincount((rows + lo + 1).ravel(), w.ravel(), len(angles_rad) * n)
        h = hist.reshape(len(angles_rad), n)
        out[0] += (h * h).sum(axis=1)
        # points on the fullest line: three bins, so that the range noise's spread across bins still counts
        line = h[:, :-2] + h[:, 1:-1] + h[:, 2:] if n > 2 else h
        out[1] = np.maximum(out[1], line.max(axis=1))
    return out


def axis_heading_offset(
    points_base: FloatArray,
    predicted_rad: float,
    axis_rad: float,
    window_rad: float = math.radians(3.0),
    step_rad: float = math.radians(0.1),
    bin_m: float = 0.03,
) -> AxisFit | None:
    """The heading offset in [-window, window] at which the scan (base-frame points) lines up best with the axes
    at ``axis_rad`` (mod 90 degrees), given the predicted heading; None without points. Coarse steps, then a
    parabola through the best step and its neighbours."""
    if len(points_base) < 3:
        return None
    offsets = np.arange(-window_rad, window_rad + 0.5 * step_rad, step_rad)
    score, longest = sharpness(np.asarray(points_base, dtype=np.float64), predicted_rad - axis_rad + offsets, bin_m)
    k = int(np.argmax(score))
    edge = max(score[0], score[-1])
    if 0 < k < len(offsets) - 1:
        a, b, c = score[k - 1], score[k], score[k + 1]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den < 0 else 0.0
    else:
        frac = 0.0
    return AxisFit(float(offsets[k] + frac * step_rad), float(longest[k]), float(score[k] / max(edge, 1e-12)))


class WallAxes:
    """The SLAM node's use of the kernel: the first keyframe whose scan shows a long straight wall (1.5x the points
    and a peak 2x as sharp as later ones need, over the whole 90 degrees) sets the map's wall axes, a variable in
    the pose graph; each later keyframe that lines up with them within the window measures its heading against
    them. ``on_set`` is called when the axes are set (the bias estimator restarts: its anchors had another
    reference)."""

    def __init__(self, config: SlamConfig, graph: PoseGraph, on_set: Callable[[], None]) -> None:
        self.config = config
        self.graph = graph
        self.on_set = on_set
        self.measurements = 0
        # the axes' first value (map frame, mod 90 degrees), its time, and the bias turn taken off until then
        self._set: tuple[float, float, float] | None = None
        self._corrected = False

    def measure(self, k: int, pose: Pose2D, points: FloatArray, stamp_s: float, bias_turn_rad: float) -> bool:
        """Keyframe ``k`` at ``pose`` with its scan's base-frame points: sets the axes, or adds a heading
        measurement, or neither. Whether a measurement was added."""
        cfg = self.config
        if not cfg.manhattan_heading or len(points) < cfg.manhattan_min_wall_points:
            return False
        step = math.radians(0.1)
        if self._set is None:
            fit = axis_heading_offset(points, pose.theta, 0.0, math.pi / 4, step, cfg.manhattan_bin_m)
            if fit is not None and fit.wall_points >= 1.5 * cfg.manhattan_min_wall_points and fit.contrast >= 2.0:
                # the walls line up with the map's axes turned by -offset (mod 90 degrees) at this pose's heading
                axis = math.remainder(-fit.offset_rad, math.pi / 2)
                self.graph.add_axis(axis)
                self._set = (axis, stamp_s, bias_turn_rad)
                self.on_set()
            return False
        window = math.radians(cfg.manhattan_window_deg)
        fit = axis_heading_offset(points, pose.theta, self.graph.axis_rad(), window, step, cfg.manhattan_bin_m)
        if (
            fit is None
            or fit.wall_points < cfg.manhattan_min_wall_points
            or fit.contrast < cfg.manhattan_min_contrast
            or abs(fit.offset_rad) >= window - step  # the peak at the window's edge: no right-angle wall in sight
        ):
            return False
        sigma = math.radians(cfg.manhattan_sigma_deg)
        self.graph.add_heading(k, pose.theta + fit.offset_rad, sigma, cfg.loop_kernel_scale)
        self.measurements += 1
        return True

    def correct(self, bias_radps: float, bias_sd_radps: float, start_stamp_s: float) -> None:
        """The axes were set at a pose whose heading had drifted since the start by the gyro's bias less what the
        estimate then took off (the axes turn the same); once the bias is known well enough that this drift is
        known to ``manhattan_axis_sd_deg``, the axes get that measurement (once)."""
        if self._set is None or self._corrected:
            return
        axis, stamp, used = self._set
        span = stamp - start_stamp_s
        sd = bias_sd_radps * span
        if sd > math.radians(self.config.manhattan_axis_sd_deg):
            return
        drift = bias_radps * span - used
        self.graph.anchor_axis(axis - drift, max(sd, math.radians(0.01)))
        self._corrected = True

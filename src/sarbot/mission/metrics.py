"""Mission metrics from ground truth (DESIGN.md section 4). Metrics code may read the simulator's truth; nothing
here feeds back into the autonomy stack.

Coverage: the ground-truth free cells (0.05 m grid) connected to the start cell through free cells
(4-connected); coverage is the fraction of them that the SLAM map marks known (free or occupied), the SLAM map
being placed in the world through the start pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from sarbot.core.grid import FREE, UNKNOWN, OccupancyGrid
from sarbot.core.transforms import Pose2D

FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


class CoverageMeter:
    """Precomputes the reachable free cells of the truth; :meth:`measure` scores a SLAM map against them."""

    def __init__(self, truth: OccupancyGrid, start: Pose2D, map_T_world: Pose2D | None = None) -> None:
        free = truth.data == FREE
        labels, _ = ndimage.label(free, structure=FOUR_CONNECTED)
        i, j = truth.world_to_cell(start.x, start.y)
        start_label = labels[int(j), int(i)]
        if start_label == 0:
            raise ValueError(f"start ({start.x:.2f}, {start.y:.2f}) is not in free space")
        jj, ii = np.nonzero(labels == start_label)
        x, y = truth.cell_to_world(ii, jj)
        # cell centres of the truth, expressed in the SLAM map frame (identity when the map starts at the start pose)
        pts = np.stack([x, y], axis=1)
        self._pts = (map_T_world or Pose2D.identity()).transform_points(pts)
        self.reachable_cells = len(pts)
        self.reachable_area_m2 = self.reachable_cells * truth.resolution_m**2
        # the map cell (flat index) of each truth point inside the map, kept while the map's geometry holds:
        # a map grows now and then, and is read once a second
        self._geometry: tuple[float, float, float, tuple[int, ...]] | None = None
        self._cells = np.zeros(0, dtype=np.int64)

    def measure(self, slam_map: OccupancyGrid) -> float:
        """Fraction of reachable truth cells that the map marks known."""
        if not self.reachable_cells:
            return 0.0
        geometry = (slam_map.origin_x_m, slam_map.origin_y_m, slam_map.resolution_m, slam_map.data.shape)
        if geometry != self._geometry:
            i, j = slam_map.world_to_cell(self._pts[:, 0], self._pts[:, 1])
            inside = slam_map.in_bounds(i, j)
            self._cells = j[inside] * slam_map.width + i[inside]
            self._geometry = geometry
        known = np.count_nonzero(slam_map.data.ravel()[self._cells] != UNKNOWN)
        return float(known / self.reachable_cells)


def time_to(samples: Sequence[tuple[float, float]], level: float) -> float | None:
    """First time (s) at which the sampled value reaches ``level``; None if never."""
    for t, v in samples:
        if v >= level - 1e-12:
            return t
    return None


def pose_errors(est: Sequence[Pose2D], truth: Sequence[Pose2D]) -> npt.NDArray[np.float64]:
    """Position error per pair (m), in the shared start frame (no alignment, DESIGN.md section 4)."""
    return np.array([math.hypot(a.x - b.x, a.y - b.y) for a, b in zip(est, truth, strict=True)], dtype=np.float64)


def match_hazards(
    reports: Sequence[tuple[str, float, float]], truth: Sequence[tuple[str, float, float]], gate_m: float = 1.0
) -> tuple[list[float | None], dict[str, dict[str, object]], int]:
    """One-to-one matching of reports to the nearest true object of their kind within ``gate_m`` (greedy by
    distance). Returns each report's error (None if unmatched), a per-kind summary and the false-report count."""
    pairs = sorted(
        (math.hypot(rx - tx, ry - ty), a, b)
        for a, (rk, rx, ry) in enumerate(reports)
        for b, (tk, tx, ty) in enumerate(truth)
        if rk == tk
    )
    err: list[float | None] = [None] * len(reports)
    used: set[int] = set()
    for d, a, b in pairs:
        if d > gate_m or err[a] is not None or b in used:
            continue
        err[a] = d
        used.add(b)
    summary: dict[str, dict[str, object]] = {}
    for kind in ("fire", "victim", "smoke"):
        errs = [e for (k, _, _), e in zip(reports, err, strict=True) if k == kind and e is not None]
        summary[kind] = {
            "truth": sum(1 for k, _, _ in truth if k == kind),
            "found": len(errs),
            "mean_error_m": round(float(np.mean(errs)), 4) if errs else None,
        }
    false_reports = sum(1 for e in err if e is None)
    return err, summary, false_reports

"""Scan filtering before SLAM, the costmap and perception see a sweep: a speckle filter, as ROS's laser_filters
``LaserScanSpeckleFilter`` (distance type) does for the driver's output.

Dust, smoke or spray in front of a LiDAR give single returns short of the true surface; each one would mark an
occupied cell in free space (one hit is enough for the log-odds map) and an obstacle in the costmap, and the
navigator would plan round phantoms. A true surface returns on neighbouring beams at nearly the same range, a
speckle alone. So a return is kept only when at least ``min_neighbours`` of the ``window`` beams on either side
(the sweep is circular) have a return within ``max_range_difference_m + range_difference_frac * r`` of its range
r (the allowance grows with range: neighbouring returns on a wall seen at a grazing angle differ more far away);
the others become NaN, REP 117's mark of an invalid reading, which every consumer skips. The cost: an object narrower
than two beams' spacing (6 cm at 3.5 m with 360 beams) is not seen until the robot is nearer.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from sarbot.core.messages import LaserScan

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SpeckleParams:
    window: int = 2  # beams on each side
    min_neighbours: int = 1
    max_range_difference_m: float = 0.05
    range_difference_frac: float = 0.05


def speckle_keep(ranges_m: FloatArray, p: SpeckleParams) -> npt.NDArray[np.bool_]:
    """Per beam: a finite return with enough neighbours near its range (True), or not (False); beams without a
    finite return (+-inf, NaN) are False."""
    r = np.asarray(ranges_m, dtype=np.float64)
    finite = np.isfinite(r)
    allow = p.max_range_difference_m + p.range_difference_frac * np.where(finite, r, 0.0)
    count = np.zeros(r.shape, dtype=np.int64)
    with np.errstate(invalid="ignore"):  # inf - inf: not a neighbour
        for k in range(1, p.window + 1):
            for shift in (k, -k):
                other = np.roll(r, shift)
                count += (np.abs(other - r) <= allow) & np.isfinite(other)
    return finite & (count >= p.min_neighbours)


def speckle_filter(scan: LaserScan, p: SpeckleParams) -> LaserScan:
    """The sweep with its isolated finite returns made NaN (invalid); no-return and too-near beams as they were."""
    r = scan.ranges_m
    drop = np.isfinite(r) & ~speckle_keep(r, p)
    if not drop.any():
        return scan
    out = r.copy()
    out[drop] = np.nan
    return replace(scan, ranges_m=out)

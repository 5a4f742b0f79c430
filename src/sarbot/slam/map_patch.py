"""Local map rebuilds: after a loop closure, re-integrate only the scans whose poses moved, in the tiles they
reach, instead of every keyframe into a new map.

A keyframe's scan touches only cells within its sensor's reach of its pose (a box). When the optimiser moves some
keyframes, the cells whose log-odds can change are those in the boxes of the moved keyframes, at their old and at
their new poses: the *dirty tiles*. Each dirty cell's value is the in-order sum of the updates of every keyframe
whose box covers it, so re-integrating, in order, the keyframes whose boxes meet a dirty tile (moved ones at their
new poses, the others as they are in the map) into a patch, and copying the patch's dirty tiles into the map,
gives exactly the map that a whole rebuild from those poses gives. A keyframe counts as moved when its beams' far
ends shift by more than a tolerance (a fraction of a cell), so that the optimiser's sub-millimetre adjustments of
the whole graph do not make every scan dirty. Loops in a large building correct the keyframes along the loop only:
the rest of the map stays as it is.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sarbot.slam.grid_map import LogOddsMap

FloatArray = npt.NDArray[np.float64]
BoxArray = npt.NDArray[np.int64]  # (n, 4): i0, j0, i1, j1 in world cell indices, inclusive


def moved(before: FloatArray, after: FloatArray, reach_m: float, tolerance_m: float) -> npt.NDArray[np.bool_]:
    """Per pose (rows x, y, theta): whether a point ``reach_m`` away moves by more than ``tolerance_m`` (a bound:
    the translation plus the arc the rotation sweeps)."""
    dxy = np.hypot(after[:, 0] - before[:, 0], after[:, 1] - before[:, 1])
    dth = np.abs(np.angle(np.exp(1j * (after[:, 2] - before[:, 2]))))
    return np.asarray(dxy + reach_m * dth > tolerance_m)


def reach_boxes(poses: FloatArray, reach_m: float, resolution_m: float) -> BoxArray:
    """The cells each pose's scan can touch: the pose's cell +- the reach, plus a cell of margin."""
    r = int(np.ceil(reach_m / resolution_m)) + 1
    i = np.floor(poses[:, 0] / resolution_m).astype(np.int64)
    j = np.floor(poses[:, 1] / resolution_m).astype(np.int64)
    return np.stack([i - r, j - r, i + r, j + r], axis=1)


class DirtyTiles:
    """The tiles (``tile`` cells a side, on the world cell grid) covered by some boxes."""

    def __init__(self, boxes: BoxArray, tile: int) -> None:
        self.tile = tile
        t = np.floor_divide(boxes, tile)
        self.ti0, self.tj0 = int(t[:, 0].min()), int(t[:, 1].min())
        shape = (int(t[:, 3].max()) - self.tj0 + 1, int(t[:, 2].max()) - self.ti0 + 1)
        mask = np.zeros(shape, dtype=bool)
        for i0, j0, i1, j1 in t:
            mask[j0 - self.tj0 : j1 - self.tj0 + 1, i0 - self.ti0 : i1 - self.ti0 + 1] = True
        self.mask = mask
        # summed-area table: whether a box meets a dirty tile is four lookups
        self._sat = np.zeros((shape[0] + 1, shape[1] + 1), dtype=np.int64)
        self._sat[1:, 1:] = mask.cumsum(axis=0).cumsum(axis=1)

    @property
    def cells(self) -> int:
        return int(self.mask.sum()) * self.tile * self.tile

    def meets(self, boxes: BoxArray) -> npt.NDArray[np.bool_]:
        """Per box: whether it covers a cell of a dirty tile."""
        h, w = self.mask.shape
        t = np.floor_divide(boxes, self.tile)
        i0 = np.clip(t[:, 0] - self.ti0, 0, w)
        j0 = np.clip(t[:, 1] - self.tj0, 0, h)
        i1 = np.clip(t[:, 2] - self.ti0 + 1, 0, w)
        j1 = np.clip(t[:, 3] - self.tj0 + 1, 0, h)
        s = self._sat
        count = s[j1, i1] - s[j0, i1] - s[j1, i0] + s[j0, i0]
        return np.asarray((count > 0) & (i1 > i0) & (j1 > j0))

    def paste(self, patch: LogOddsMap, into: LogOddsMap) -> None:
        """Copy the dirty tiles' log-odds and observed flags from ``patch`` into ``into`` (cells the patch does not
        hold are unobserved there), growing ``into`` to hold them."""
        t = self.tile
        jj, ii = np.nonzero(self.mask)
        i0s, j0s = (ii + self.ti0) * t, (jj + self.tj0) * t
        into.cover(int(i0s.min()), int(j0s.min()), int(i0s.max()) + t - 1, int(j0s.max()) + t - 1)
        for i0, j0 in zip(i0s.tolist(), j0s.tolist(), strict=True):
            di, dj = i0 - into.origin_i, j0 - into.origin_j
            into.logodds[dj : dj + t, di : di + t] = 0.0
            into.observed[dj : dj + t, di : di + t] = False
            into.touch(i0, j0, i0 + t - 1, j0 + t - 1)
            ph, pw = patch.logodds.shape
            # the part of this tile inside the patch
            pi0, pj0 = max(i0, patch.origin_i), max(j0, patch.origin_j)
            pi1, pj1 = min(i0 + t, patch.origin_i + pw), min(j0 + t, patch.origin_j + ph)
            if pi1 <= pi0 or pj1 <= pj0:
                continue
            src = (slice(pj0 - patch.origin_j, pj1 - patch.origin_j), slice(pi0 - patch.origin_i, pi1 - patch.origin_i))
            dst = (slice(pj0 - into.origin_j, pj1 - into.origin_j), slice(pi0 - into.origin_i, pi1 - into.origin_i))
            into.logodds[dst] = patch.logodds[src]
            into.observed[dst] = patch.observed[src]


class LocalRebuild:
    """What a local rebuild re-integrates: the keyframes ``indices`` (in order) at ``poses`` (rows x, y, theta,
    every keyframe's; a moved one's new pose, the others' as in the map), whose patch replaces ``tiles`` (None:
    nothing moved)."""

    def __init__(self, tiles: DirtyTiles | None, indices: npt.NDArray[np.int64], poses: FloatArray, moved: int) -> None:
        self.tiles, self.indices, self.poses, self.moved = tiles, indices, poses, moved


def plan_local_rebuild(
    in_map: FloatArray,
    optimised: FloatArray,
    reach_m: float,
    resolution_m: float,
    tolerance_m: float,
    tile: int = 32,
    whole_fraction: float = 0.6,
) -> LocalRebuild | None:
    """The local rebuild that takes the map from the sensor poses it holds (``in_map``) to the ``optimised`` ones,
    or None where re-integrating more than ``whole_fraction`` of the keyframes would cost a whole rebuild anyway.
    A plan with no indices: nothing moved beyond the tolerance, the map stays."""
    mv = moved(in_map, optimised, reach_m, tolerance_m)
    poses = np.where(mv[:, None], optimised, in_map)
    if not mv.any():
        return LocalRebuild(None, np.zeros(0, dtype=np.int64), poses, 0)
    boxes = np.concatenate(
        [reach_boxes(in_map[mv], reach_m, resolution_m), reach_boxes(optimised[mv], reach_m, resolution_m)]
    )
    tiles = DirtyTiles(boxes, tile)
    hit = tiles.meets(reach_boxes(poses, reach_m, resolution_m))
    if hit.sum() > whole_fraction * len(hit):
        return None
    return LocalRebuild(tiles, np.flatnonzero(hit), poses, int(mv.sum()))

"""Occupancy grids: world <-> cell conversion and ROS map_server PGM + YAML input/output.

Index convention (docs/conventions.md): ``data[j, i]``, i along x (columns), j along y (rows), row 0 at the
grid origin's y, as in ROS nav_msgs/OccupancyGrid. Cell (i, j) has its centre at
``x = origin_x + (i + 0.5) r``, ``y = origin_y + (j + 0.5) r`` (DESIGN.md, Algorithm 2). Values are the ROS ones:
100 occupied, 0 free, -1 unknown.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import yaml

from sarbot.core.atomic import atomic_write_bytes, atomic_write_text

OCCUPIED = np.int8(100)
FREE = np.int8(0)
UNKNOWN = np.int8(-1)

Int8Grid = npt.NDArray[np.int8]


def distance_to(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
    """Euclidean distance (cells) from every cell to the nearest True cell of ``mask`` (inf everywhere when it has
    none). Exact (Felzenszwalb and Huttenlocher's transform, OpenCV's ``DIST_MASK_PRECISE``), the same as
    ``scipy.ndimage.distance_transform_edt(~mask)`` to float32 precision and three times faster."""
    if not mask.any():
        return np.full(mask.shape, np.inf)
    d = cv2.distanceTransform(np.ascontiguousarray(~mask, dtype=np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(d, dtype=np.float64)


def within(mask: npt.NDArray[np.bool_], radius_cells: float) -> npt.NDArray[np.bool_]:
    """Cells whose distance to the nearest True cell of ``mask`` is at most ``radius_cells``: ``distance_to(mask)
    <= radius_cells`` to the last cell (the disc's offsets pass the same float32 test), by a dilation with that
    disc, several times faster than the transform for small radii."""
    if not mask.any() or radius_cells < 0:
        return np.zeros(mask.shape, dtype=bool)
    r = math.floor(radius_cells)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = np.sqrt((xx * xx + yy * yy).astype(np.float64)).astype(np.float32) <= radius_cells
    out = cv2.dilate(mask.astype(np.uint8), disc.astype(np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return np.asarray(out > 0)


Box = tuple[int, int, int, int]  # rows j0:j1, columns i0:i1


def changed_boxes(changed: npt.NDArray[np.bool_], tile: int, margin: int) -> list[Box]:
    """Boxes covering every changed cell grown by ``margin`` cells: the changed tiles (``tile`` cells a side) are
    grown by the margin in tiles and split into 8-connected groups, one box per group."""
    h, w = changed.shape
    th, tw = -(-h // tile), -(-w // tile)
    # the changed cells' tiles from their indices: a scan of the mask and work per change (a reduction over
    # every tile of the map costs ten times more)
    jj, ii = np.divmod(np.flatnonzero(changed), w)
    tiles = np.zeros((th, tw), dtype=np.uint8)
    tiles[jj // tile, ii // tile] = 1
    m = -(-margin // tile)
    grown = cv2.dilate(tiles, np.ones((2 * m + 1, 2 * m + 1), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    n, _, stats, _ = cv2.connectedComponentsWithStats(grown, connectivity=8)
    boxes = []
    for x, y, bw, bh, _area in stats[1:n]:
        boxes.append((int(y) * tile, min(h, int(y + bh) * tile), int(x) * tile, min(w, int(x + bw) * tile)))
    return boxes


def local_updates(
    changed: npt.NDArray[np.bool_], tile: int, margin: int, whole_fraction: float
) -> list[tuple[Box, Box]] | None:
    """Where an incremental update recomputes: each of :func:`changed_boxes` with its source window (the box grown
    by ``margin``, within the grid: every cell a change can reach from, for a kernel of that reach), or None when
    the boxes cover more than ``whole_fraction`` of the grid (recompute it whole)."""
    boxes = changed_boxes(changed, tile, margin)
    if sum((j1 - j0) * (i1 - i0) for j0, j1, i0, i1 in boxes) > whole_fraction * changed.size:
        return None
    h, w = changed.shape
    return [
        ((j0, j1, i0, i1), (max(0, j0 - margin), min(h, j1 + margin), max(0, i0 - margin), min(w, i1 + margin)))
        for j0, j1, i0, i1 in boxes
    ]


def world_to_cell(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, origin_x_m: float, origin_y_m: float, resolution_m: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(i, j) of the cell containing each world point, for a grid with that origin and resolution."""
    i = np.floor((np.asarray(x_m, dtype=np.float64) - origin_x_m) / resolution_m).astype(np.int64)
    j = np.floor((np.asarray(y_m, dtype=np.float64) - origin_y_m) / resolution_m).astype(np.int64)
    return i, j


def cell_to_world(
    i: npt.ArrayLike, j: npt.ArrayLike, origin_x_m: float, origin_y_m: float, resolution_m: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """World coordinates of cell centres: origin + (index + 0.5) r."""
    x = origin_x_m + (np.asarray(i, dtype=np.float64) + 0.5) * resolution_m
    y = origin_y_m + (np.asarray(j, dtype=np.float64) + 0.5) * resolution_m
    return x, y


class MapFormatError(ValueError):
    """A map file that cannot be read; the message names the file."""


@dataclass(frozen=True, slots=True)
class OccupancyGrid:
    """A 2D occupancy grid with ROS values (100 / 0 / -1), ``data[j, i]``; origin is the world position of the
    lower-left corner of cell (0, 0) (map_server's origin, yaw 0)."""

    data: Int8Grid
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @property
    def width(self) -> int:
        """Cells along x."""
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        """Cells along y."""
        return int(self.data.shape[0])

    def world_to_cell(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], ...]:
        """(i, j) of the cell containing each point (may be outside the grid)."""
        return world_to_cell(x_m, y_m, self.origin_x_m, self.origin_y_m, self.resolution_m)

    def cell_to_world(
        self, i: npt.ArrayLike, j: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """World coordinates of cell centres (the +0.5 convention)."""
        return cell_to_world(i, j, self.origin_x_m, self.origin_y_m, self.resolution_m)

    def in_bounds(self, i: npt.ArrayLike, j: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        ii, jj = np.asarray(i), np.asarray(j)
        return np.asarray((ii >= 0) & (ii < self.width) & (jj >= 0) & (jj < self.height))

    def known_fraction(self) -> float:
        return float(np.count_nonzero(self.data != UNKNOWN)) / max(1, self.data.size)


def _yaml_path_for(pgm: Path) -> Path:
    return pgm.with_suffix(".yaml")


def write_map(grid: OccupancyGrid, pgm_path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``NAME.pgm`` + ``NAME.yaml`` in map_server format (trinary, negate 0), atomically.

    Pixels: occupied 0 (black), free 254, unknown 205; the image's top row is the grid's highest j.
    """
    pgm = Path(pgm_path)
    img = np.full(grid.data.shape, 205, dtype=np.uint8)
    img[grid.data == FREE] = 254
    img[grid.data == OCCUPIED] = 0
    img = np.ascontiguousarray(img[::-1])
    header = f"P5\n# sarbot occupancy grid\n{grid.width} {grid.height}\n255\n".encode("ascii")
    atomic_write_bytes(pgm, header + img.tobytes())
    meta = {
        "image": pgm.name,
        "mode": "trinary",
        "resolution": float(grid.resolution_m),
        "origin": [float(grid.origin_x_m), float(grid.origin_y_m), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    yml = _yaml_path_for(pgm)
    atomic_write_text(yml, yaml.safe_dump(meta, sort_keys=False))
    return pgm, yml


_PGM_HEADER = re.compile(rb"^P5\s+(?:#[^\n]*\n\s*)*(\d+)\s+(?:#[^\n]*\n\s*)*(\d+)\s+(?:#[^\n]*\n\s*)*(\d+)\s")


def read_pgm(path: str | os.PathLike[str]) -> npt.NDArray[np.uint8]:
    """Read a binary (P5) 8-bit PGM image; rows top to bottom."""
    p = Path(path)
    raw = p.read_bytes()
    m = _PGM_HEADER.match(raw)
    if m is None:
        raise MapFormatError(f"{p}: not a binary (P5) PGM image")
    w, h, maxval = (int(g) for g in m.groups())
    if maxval > 255:
        raise MapFormatError(f"{p}: 16-bit PGM is not supported (maxval {maxval})")
    body = raw[m.end() : m.end() + w * h]
    if len(body) != w * h:
        raise MapFormatError(f"{p}: truncated image data ({len(body)} of {w * h} bytes)")
    return np.frombuffer(body, dtype=np.uint8).reshape(h, w).copy()


def read_map(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a map_server YAML (+ its image) into an :class:`OccupancyGrid` (trinary interpretation)."""
    yp = Path(yaml_path)
    try:
        meta = yaml.safe_load(yp.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise MapFormatError(f"{yp}: cannot read map YAML: {exc}") from exc
    if not isinstance(meta, dict):
        raise MapFormatError(f"{yp}: map YAML must be a mapping")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFormatError(f"{yp}: missing field '{key}'")
    origin = meta["origin"]
    if float(origin[2]) != 0.0:
        raise MapFormatError(f"{yp}: origin yaw {origin[2]} is not supported (only 0)")
    img = read_pgm(yp.parent / str(meta["image"]))
    p = img.astype(np.float64) / 255.0
    if not int(meta.get("negate", 0)):
        p = 1.0 - p
    data = np.full(img.shape, UNKNOWN, dtype=np.int8)
    data[p > float(meta.get("occupied_thresh", 0.65))] = OCCUPIED
    data[p < float(meta.get("free_thresh", 0.196))] = FREE
    return OccupancyGrid(
        np.ascontiguousarray(data[::-1]), float(meta["resolution"]), float(origin[0]), float(origin[1])
    )


def grid_for_extent(
    x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float, resolution_m: float, fill: int = -1
) -> OccupancyGrid:
    """An empty grid covering the rectangle, origin snapped down to a multiple of the resolution."""
    ox = math.floor(x_min_m / resolution_m) * resolution_m
    oy = math.floor(y_min_m / resolution_m) * resolution_m
    w = math.ceil((x_max_m - ox) / resolution_m - 1e-9)
    h = math.ceil((y_max_m - oy) / resolution_m - 1e-9)
    return OccupancyGrid(np.full((h, w), fill, dtype=np.int8), resolution_m, ox, oy)

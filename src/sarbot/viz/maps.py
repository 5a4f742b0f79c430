"""Map images: an occupancy grid as an RGB picture (north up) with trajectories and markers drawn in world
coordinates. Pure functions returning arrays; :func:`save_png` and :func:`save_figure` write atomically."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sarbot.core.atomic import atomic_write_bytes
from sarbot.core.grid import FREE, OCCUPIED, OccupancyGrid

RGB = tuple[int, int, int]
Image = npt.NDArray[np.uint8]


# one colour per robot of a team (RGB), repeating beyond seven
TEAM_RGB = [(30, 160, 30), (230, 120, 0), (0, 140, 220), (200, 0, 160), (120, 90, 40), (0, 170, 150), (90, 90, 220)]


def grid_image(grid: OccupancyGrid, scale: int = 2) -> Image:
    """RGB image of a grid (free white, occupied black, unknown grey), top row = highest y, ``scale`` px/cell."""
    img = np.full((*grid.data.shape, 3), 160, dtype=np.uint8)
    img[grid.data == FREE] = 245
    img[grid.data == OCCUPIED] = 20
    img = np.ascontiguousarray(img[::-1])
    if scale != 1:
        img = np.asarray(cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), dtype=np.uint8)
    return img


def world_to_pixel(grid: OccupancyGrid, scale: int, xy: npt.ArrayLike) -> npt.NDArray[np.int32]:
    """Pixel (column, row) of world points in :func:`grid_image`'s picture."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    col = (p[:, 0] - grid.origin_x_m) / grid.resolution_m * scale
    row = (grid.height - (p[:, 1] - grid.origin_y_m) / grid.resolution_m) * scale
    return np.stack([col, row], axis=1).round().astype(np.int32)


def draw_path(img: Image, grid: OccupancyGrid, scale: int, xy: npt.ArrayLike, color: RGB, thickness: int = 2) -> None:
    pts = world_to_pixel(grid, scale, xy)
    if len(pts) >= 2:
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, color, thickness, cv2.LINE_AA)


def draw_markers(
    img: Image,
    grid: OccupancyGrid,
    scale: int,
    xy: Sequence[tuple[float, float]],
    color: RGB,
    radius_px: int = 6,
    labels: Sequence[str] | None = None,
) -> None:
    for k, (col, row) in enumerate(world_to_pixel(grid, scale, list(xy)) if len(xy) else []):
        cv2.circle(img, (int(col), int(row)), radius_px, color, 2, cv2.LINE_AA)
        if labels is not None:
            cv2.putText(
                img,
                labels[k],
                (int(col) + radius_px + 2, int(row) - radius_px),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.45,
                color,
                1,
                cv2.LINE_AA,
            )


def draw_robot(img: Image, grid: OccupancyGrid, scale: int, x: float, y: float, theta: float, color: RGB) -> None:
    c = world_to_pixel(grid, scale, [(x, y), (x + 0.35 * np.cos(theta), y + 0.35 * np.sin(theta))])
    cv2.circle(img, (int(c[0, 0]), int(c[0, 1])), max(3, int(0.15 / grid.resolution_m * scale)), color, 2)
    cv2.line(img, (int(c[0, 0]), int(c[0, 1])), (int(c[1, 0]), int(c[1, 1])), color, 2, cv2.LINE_AA)


def save_png(path: str | os.PathLike[str], rgb: Image) -> None:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:  # pragma: no cover
        raise RuntimeError(f"cannot encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """A matplotlib figure as a PNG, written atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())

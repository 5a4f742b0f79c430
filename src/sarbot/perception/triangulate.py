"""Bearing-only triangulation: the least-squares intersection of 2D rays.

For rays with origins o_i and unit directions d_i, the point p minimising the summed squared perpendicular
distances sum_i |(I - d_i d_i^T)(p - o_i)|^2 solves A p = b with A = sum_i (I - d_i d_i^T) and
b = sum_i (I - d_i d_i^T) o_i (Hartley & Zisserman's linear triangulation, in the plane). A's smaller eigenvalue
measures how far apart the viewing directions are (0 for parallel rays): below ``min_spread`` the point is not
observable and None is returned. Used for smoke, which a depth camera and the LiDAR see through;
:func:`rays_distance` tells how close rays pass to a point (a fire: the smoke's source).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def intersect_rays(
    origins: FloatArray, directions: FloatArray, min_spread: float = 0.03
) -> tuple[FloatArray, FloatArray] | None:
    """(point (2,), covariance (2, 2) up to the residual scale) or None for too little angular spread.

    ``min_spread`` is the smaller eigenvalue of A over the number of rays: sin^2 of the angle between two rays
    over 2 (0.03: about 14 degrees apart)."""
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    if len(o) < 2:
        return None
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    P = np.eye(2)[None] - d[:, :, None] * d[:, None, :]  # (N, 2, 2) projectors onto each ray's normal
    A = P.sum(axis=0)
    b = np.einsum("nij,nj->i", P, o)
    if np.linalg.eigvalsh(A)[0] / len(o) < min_spread:
        return None
    p = np.linalg.solve(A, b)
    res = np.einsum("nij,nj->ni", P, p[None] - o)
    s2 = float(np.sum(res**2)) / max(len(o) - 2, 1)
    return p, np.linalg.inv(A) * max(s2, 1e-6)


def ray_distance(point: FloatArray, origin: FloatArray, direction: FloatArray) -> float:
    """Distance from a point to a ray (to its origin when the point lies behind it)."""
    d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
    v = np.asarray(point, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    t = float(v @ d)
    return float(np.linalg.norm(v - max(t, 0.0) * d))


def rays_distance(point: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """Distances from a point to each ray of ``rays`` (N x 4: origin, unit direction), as :func:`ray_distance`."""
    v = point[None, :] - rays[:, :2]
    t = np.maximum((v * rays[:, 2:]).sum(axis=1), 0.0)
    return np.asarray(np.hypot(*(v - t[:, None] * rays[:, 2:]).T))

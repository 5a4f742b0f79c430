"""The pose graph (Lu and Milios 1997; GTSAM Pose2 factors): minimise the sum of squared odometry residuals and
scan-match / loop-closure residuals, each weighted by its covariance (DESIGN.md section 1, SLAM). Loop closures
carry a Cauchy robust kernel (and are gated on their Mahalanobis distance before they are added, see
``SlamNode``) so that a wrong closure is rejected or down-weighted instead of bending the whole map.
Optimised incrementally with iSAM2; exported in g2o format."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import gtsam
import numpy as np
import numpy.typing as npt

from sarbot.core.transforms import Pose2D

FloatArray = npt.NDArray[np.float64]
PRIOR_SIGMAS = np.array([1e-3, 1e-3, 1e-4])  # the first node anchors the map frame
AXIS_KEY = int(gtsam.symbol("a", 0))  # the wall axes' variable (nodes are 0, 1, ...)


@dataclass(frozen=True, slots=True)
class Edge:
    kind: str  # "odometry", "scan_match" or "loop"
    i: int
    j: int
    measured: Pose2D  # pose of j in i's frame
    covariance: FloatArray


def _gtsam_pose(p: Pose2D) -> gtsam.Pose2:
    return gtsam.Pose2(p.x, p.y, p.theta)


def _pose(p: gtsam.Pose2) -> Pose2D:
    return Pose2D(float(p.x()), float(p.y()), float(p.theta()))


def _first_xyt(values: gtsam.Values, n: int) -> FloatArray:
    """The poses (x, y, theta) of keys 0 .. n-1 (the keyframes; the axis variable's key sorts after them), read in
    one call: the same numbers as ``atPose2(k)`` each, without a wrapper call per coordinate."""
    xyt = gtsam.utilities.extractPose2(values)
    if xyt.shape[0] < n:
        raise RuntimeError(f"the estimate holds {xyt.shape[0]} poses, the graph {n}")
    return np.asarray(xyt[:n], dtype=np.float64)


class PoseGraph:
    """Nodes are keyframe poses; edges are relative-pose measurements with covariances."""

    def __init__(self, loop_kernel_scale: float = 3.0) -> None:
        self._isam = gtsam.ISAM2(gtsam.ISAM2Params())
        self._pending = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        # the estimates as rows (x, y, theta) of an array that grows by doubling, and as Pose2D, built on demand:
        # a mission's graph holds thousands of nodes, and per-node Python objects or passes cost in proportion
        self._xyt = np.zeros((64, 3))
        self._n = 0
        self._list: list[Pose2D] | None = []
        self._fresh = True  # every pose is iSAM2's current estimate (no update since the last full read)
        self.edges: list[Edge] = []
        self.loops: list[tuple[int, int]] = []  # the loop edges' (i, j), in the order added
        self._has_axis = False
        self._axis_rad = 0.0
        self._kernel = loop_kernel_scale

    def __len__(self) -> int:
        return self._n

    @property
    def poses(self) -> list[Pose2D]:
        if self._list is None:
            self._list = [Pose2D(x, y, t) for x, y, t in self._xyt[: self._n].tolist()]
        return list(self._list)

    def pose(self, k: int) -> Pose2D:
        if self._list is not None:
            return self._list[k]
        if not -self._n <= k < self._n:
            raise IndexError(f"node {k} of {self._n}")
        x, y, t = self._xyt[k % self._n].tolist()
        return Pose2D(x, y, t)

    def xyt(self) -> FloatArray:
        """Every node's estimate as an (N, 3) array of x (m), y (m), theta (rad): a copy."""
        return self._xyt[: self._n].copy()

    def _set(self, k: int, p: Pose2D) -> None:
        self._xyt[k] = (p.x, p.y, p.theta)
        if self._list is not None:
            self._list[k] = p

    def _set_all(self, xyt: FloatArray) -> None:
        self._xyt[: len(xyt)] = xyt
        self._list = None

    def add_node(self, initial: Pose2D) -> int:
        k = self._n
        if k == len(self._xyt):
            self._xyt = np.concatenate([self._xyt, np.zeros_like(self._xyt)])
        self._n += 1
        self._xyt[k] = (initial.x, initial.y, initial.theta)
        if self._list is not None:
            self._list.append(initial)
        self._fresh = False
        self._pending_values.insert(k, _gtsam_pose(initial))
        if k == 0:
            noise = gtsam.noiseModel.Diagonal.Sigmas(PRIOR_SIGMAS)
            self._pending.add(gtsam.PriorFactorPose2(0, _gtsam_pose(initial), noise))
        return k

    def add_edge(self, kind: str, i: int, j: int, measured: Pose2D, covariance: FloatArray) -> None:
        cov = np.asarray(covariance, dtype=np.float64)
        gaussian = gtsam.noiseModel.Gaussian.Covariance(cov)
        if kind == "loop":
            kernel = gtsam.noiseModel.mEstimator.Cauchy.Create(self._kernel)
            self._pending.add(
                gtsam.BetweenFactorPose2(i, j, _gtsam_pose(measured), gtsam.noiseModel.Robust.Create(kernel, gaussian))
            )
        else:
            self._pending.add(gtsam.BetweenFactorPose2(i, j, _gtsam_pose(measured), gaussian))
        self.edges.append(Edge(kind, i, j, measured, cov))
        if kind == "loop":
            self.loops.append((i, j))

    def add_axis(self, initial_rad: float) -> None:
        """A variable for the building's wall axes (its angle; the position is unused): heading measurements
        relate nodes to it, and it floats until :meth:`anchor_axis` fixes it."""
        assert not self._has_axis
        self._has_axis = True
        self._axis_rad = initial_rad
        self._pending_values.insert(AXIS_KEY, gtsam.Pose2(0.0, 0.0, initial_rad))
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1.0, 1.0, 10.0]))
        self._pending.add(gtsam.PriorFactorPose2(AXIS_KEY, gtsam.Pose2(0.0, 0.0, initial_rad), noise))

    def axis_rad(self) -> float:
        """The wall axes' angle, as last optimised."""
        return self._axis_rad

    def add_heading(self, k: int, heading_rad: float, sigma_rad: float, kernel_scale: float) -> None:
        """Node ``k``'s heading measured against the wall axes (``heading_rad`` in the map frame at the axes'
        current angle; positions left free), with a Cauchy kernel."""
        assert self._has_axis
        p = self.pose(k)
        axis = Pose2D(0.0, 0.0, self._axis_rad)
        rel = axis.between(Pose2D(p.x, p.y, heading_rad))
        gaussian = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e3, 1e3, sigma_rad]))
        robust = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(kernel_scale), gaussian)
        self._pending.add(gtsam.BetweenFactorPose2(AXIS_KEY, k, _gtsam_pose(rel), robust))

    def anchor_axis(self, axis_rad: float, sigma_rad: float) -> None:
        """A measurement of the wall axes' angle in the map frame."""
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1.0, 1.0, sigma_rad]))
        self._pending.add(gtsam.PriorFactorPose2(AXIS_KEY, gtsam.Pose2(0.0, 0.0, axis_rad), noise))

    def optimize(self, extra_iterations: int = 0, refresh_last: int | None = None) -> None:
        """Fold the new nodes and edges into iSAM2 and update the pose estimates: all of them, or only the last
        ``refresh_last`` (cheap; older ones barely move without a loop closure)."""
        self._isam.update(self._pending, self._pending_values)
        self._fresh = False
        for _ in range(extra_iterations):
            self._isam.update()
        self._pending = gtsam.NonlinearFactorGraph()
        self._pending_values = gtsam.Values()
        n = self._n
        if refresh_last is None or refresh_last >= n:
            self._set_all(_first_xyt(self._isam.calculateEstimate(), n))
            self._fresh = True
        else:
            for k in range(n - refresh_last, n):
                self._set(k, _pose(self._isam.calculateEstimatePose2(k)))
        if self._has_axis:
            self._axis_rad = float(self._isam.calculateEstimatePose2(AXIS_KEY).theta())

    def refresh(self) -> None:
        """Re-read every pose estimate from iSAM2 (nothing to do when no update came since the last read)."""
        if self._n and not self._fresh:
            self._set_all(_first_xyt(self._isam.calculateEstimate(), self._n))
            self._fresh = True

    def loop_closures(self) -> int:
        return len(self.loops)

    def write_g2o(self, path: str | os.PathLike[str]) -> Path:
        """VERTEX_SE2 / EDGE_SE2 lines (information matrix upper triangle), as read by g2o and GTSAM's readG2o."""
        from sarbot.core.atomic import atomic_write_text

        lines = [f"VERTEX_SE2 {k} {p.x:.6f} {p.y:.6f} {p.theta:.6f}" for k, p in enumerate(self.poses)]
        for e in self.edges:
            info = np.linalg.inv(e.covariance)
            m = e.measured
            lines.append(
                f"EDGE_SE2 {e.i} {e.j} {m.x:.6f} {m.y:.6f} {m.theta:.6f} "
                f"{info[0, 0]:.6g} {info[0, 1]:.6g} {info[0, 2]:.6g} {info[1, 1]:.6g} {info[1, 2]:.6g} {info[2, 2]:.6g}"
            )
        return atomic_write_text(path, "\n".join(lines) + "\n")

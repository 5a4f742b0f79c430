"""How much noisier the odometry is than its model: innovation-based adaptive noise estimation (Mehra 1970, "On
the identification of variances and adaptive Kalman filtering"), applied to the scan matcher's prior.

Each scan match fuses the odometry's prediction x0 (information Omega) with the scan (information H_s) into the
posterior x (information H = H_s + Omega). The scan alone would have given x_s = H_s^-1 (H x - Omega x0), so the
innovation nu = x_s - x0 = H_s^-1 H (x - x0) needs no second match. Where the scan fixes a direction well, nu
there is the odometry's error plus the scan's; its square, less the scan's variance, over the odometry model's
variance, estimates the factor by which the model understates the odometry. A running median over recent
matches (robust to a bad match), divided by the median of chi-square(1) (0.455), gives the factor, never below 1:
a model that is right or conservative is left alone, one that is too tight (a real robot's odometry, which a
wheel model fitted elsewhere understates) is widened until the scans can correct it.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

CHI2_1_MEDIAN = 0.4549


class OdometryNoiseScale:
    """Variance factors for the odometry model: translation (x, y) and heading."""

    def __init__(self, window: int = 25, max_factor: float = 400.0, min_samples: int = 5) -> None:
        self._xy: deque[float] = deque(maxlen=window)
        self._th: deque[float] = deque(maxlen=window)
        self.max_factor = max_factor
        self.min_samples = min_samples
        self.xy_factor = 1.0
        self.theta_factor = 1.0

    def add(
        self, delta: FloatArray, information: FloatArray, prior_information: FloatArray, model_cov: FloatArray
    ) -> None:
        """One match: ``delta`` = posterior - prior (x, y, theta), the posterior's ``information``, the prior's
        information used in the match, and the unscaled odometry model's covariance of the step."""
        hs = information - prior_information
        w, v = np.linalg.eigh(0.5 * (hs + hs.T))
        if w[-1] <= 0:
            return
        w = np.maximum(w, 1e-9 * w[-1])
        hs_inv = (v / w) @ v.T
        nu = hs_inv @ (information @ delta)
        # heading: the scan fixes it wherever it matched at all
        var_scan_th = hs_inv[2, 2]
        self._th.append((nu[2] ** 2 - var_scan_th) / model_cov[2, 2])
        # translation: along the direction the scan fixes best (never along a bare corridor)
        cxy = hs_inv[:2, :2]
        wx, vx = np.linalg.eigh(0.5 * (cxy + cxy.T))
        u = vx[:, 0]
        along = float(u @ nu[:2])
        self._xy.append((along**2 - wx[0]) / float(u @ model_cov[:2, :2] @ u))
        self.theta_factor = self._factor(self._th)
        self.xy_factor = self._factor(self._xy)

    def _factor(self, values: deque[float]) -> float:
        if len(values) < self.min_samples:
            return 1.0
        f = float(np.median(np.asarray(values))) / CHI2_1_MEDIAN
        return min(self.max_factor, max(1.0, f)) if math.isfinite(f) else 1.0

    def scale(self, cov: FloatArray) -> FloatArray:
        """The model's covariance with the measured factors applied."""
        s = np.array([math.sqrt(self.xy_factor), math.sqrt(self.xy_factor), math.sqrt(self.theta_factor)])
        return np.asarray(cov * np.outer(s, s), dtype=np.float64)

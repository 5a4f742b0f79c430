"""Differential-drive kinematics kernels (pure functions).

Unicycle model (DESIGN.md): x' = v cos(theta), y' = v sin(theta), theta' = omega. Wheel speeds:
omega_r,l = (v +- omega L / 2) / r. Odometry integrates encoder increments with the exact arc (constant v, omega
over the increment), as a real robot's firmware does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sarbot.core.transforms import Pose2D, wrap_angle


@dataclass(frozen=True, slots=True)
class DriveLimits:
    """Velocity (m/s, rad/s) and acceleration (m/s^2, rad/s^2) limits of a differential-drive base."""

    max_linear_mps: float
    max_angular_radps: float
    max_linear_accel_mps2: float
    max_angular_accel_radps2: float
    max_wheel_speed_radps: float


def limit_twist(target_v: float, target_w: float, prev_v: float, prev_w: float, dt_s: float,
                limits: DriveLimits, wheel_radius_m: float, wheel_separation_m: float) -> tuple[float, float]:
    """Clamp a command to the velocity limits, then to what the acceleration limits allow within ``dt_s``, then
    scale (v, omega) together (keeping the curvature) so that neither wheel exceeds its top speed."""
    v = min(max(target_v, -limits.max_linear_mps), limits.max_linear_mps)
    w = min(max(target_w, -limits.max_angular_radps), limits.max_angular_radps)
    dv, dw = limits.max_linear_accel_mps2 * dt_s, limits.max_angular_accel_radps2 * dt_s
    v = min(max(v, prev_v - dv), prev_v + dv)
    w = min(max(w, prev_w - dw), prev_w + dw)
    wl, wr = wheel_speeds(v, w, wheel_radius_m, wheel_separation_m)
    peak = max(abs(wl), abs(wr))
    if peak > limits.max_wheel_speed_radps:
        scale = limits.max_wheel_speed_radps / peak
        v, w = v * scale, w * scale
    return v, w


def wheel_speeds(v_mps: float, w_radps: float, wheel_radius_m: float,
                 wheel_separation_m: float) -> tuple[float, float]:
    """(left, right) wheel angular speeds (rad/s) for a body twist."""
    half = wheel_separation_m / 2.0
    return (v_mps - w_radps * half) / wheel_radius_m, (v_mps + w_radps * half) / wheel_radius_m


def odometry_increment(dphi_left_rad: float, dphi_right_rad: float, wheel_radius_m: float,
                       wheel_separation_m: float) -> tuple[float, float]:
    """(distance travelled m, heading change rad) from wheel angle increments."""
    sl, sr = dphi_left_rad * wheel_radius_m, dphi_right_rad * wheel_radius_m
    return (sl + sr) / 2.0, (sr - sl) / wheel_separation_m


def integrate_arc(pose: Pose2D, ds_m: float, dtheta_rad: float) -> Pose2D:
    """Advance a pose along a circular arc of length ``ds_m`` turning ``dtheta_rad`` (exact for constant v, w)."""
    if abs(dtheta_rad) < 1e-9:
        dx, dy = ds_m * math.cos(pose.theta + dtheta_rad / 2), ds_m * math.sin(pose.theta + dtheta_rad / 2)
    else:
        radius = ds_m / dtheta_rad
        dx = radius * (math.sin(pose.theta + dtheta_rad) - math.sin(pose.theta))
        dy = -radius * (math.cos(pose.theta + dtheta_rad) - math.cos(pose.theta))
    return Pose2D(pose.x + dx, pose.y + dy, wrap_angle(pose.theta + dtheta_rad))

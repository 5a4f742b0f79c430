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


def limit_twist(
    target_v: float,
    target_w: float,
    prev_v: float,
    prev_w: float,
    dt_s: float,
    limits: DriveLimits,
    wheel_radius_m: float,
    wheel_separation_m: float,
) -> tuple[float, float]:
    """The admissible twist closest to the target along the straight line from the previous one.

    Clamp to the velocity limits and to what the acceleration limits allow within ``dt_s``; if a wheel would
    then exceed its top speed, stop on the segment from the previous (feasible) twist towards it where the
    fastest wheel reaches its limit. Both sets are convex, so the result satisfies every limit.
    """
    v = min(max(target_v, -limits.max_linear_mps), limits.max_linear_mps)
    w = min(max(target_w, -limits.max_angular_radps), limits.max_angular_radps)
    dv, dw = limits.max_linear_accel_mps2 * dt_s, limits.max_angular_accel_radps2 * dt_s
    v = min(max(v, prev_v - dv), prev_v + dv)
    w = min(max(w, prev_w - dw), prev_w + dw)
    top = limits.max_wheel_speed_radps
    end = wheel_speeds(v, w, wheel_radius_m, wheel_separation_m)
    if max(abs(end[0]), abs(end[1])) <= top:
        return v, w
    start = wheel_speeds(prev_v, prev_w, wheel_radius_m, wheel_separation_m)
    if max(abs(start[0]), abs(start[1])) > top:  # previous twist already infeasible: scale the target down
        scale = top / max(abs(end[0]), abs(end[1]))
        return v * scale, w * scale
    s = 1.0
    for a, b in zip(start, end, strict=True):
        step = b - a
        if abs(b) > top and step != 0.0:
            s = min(s, ((top if step > 0 else -top) - a) / step)
    s = max(0.0, s)
    return prev_v + s * (v - prev_v), prev_w + s * (w - prev_w)


def wheel_speeds(v_mps: float, w_radps: float, wheel_radius_m: float, wheel_separation_m: float) -> tuple[float, float]:
    """(left, right) wheel angular speeds (rad/s) for a body twist."""
    half = wheel_separation_m / 2.0
    return (v_mps - w_radps * half) / wheel_radius_m, (v_mps + w_radps * half) / wheel_radius_m


def odometry_increment(
    dphi_left_rad: float, dphi_right_rad: float, wheel_radius_m: float, wheel_separation_m: float
) -> tuple[float, float]:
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

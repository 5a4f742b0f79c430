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
    """An admissible twist near the target: within the velocity limits, within what the acceleration limits
    allow in ``dt_s`` from the previous twist, and with neither wheel above its top speed.

    When the wheels' limit binds, rotation has priority (as in Nav2's velocity smoother with a kinematic limit):
    the linear speed gives way first; only if it cannot slow down fast enough does the turn rate give way too.
    """
    half = wheel_separation_m / 2.0
    edge = limits.max_wheel_speed_radps * wheel_radius_m  # top wheel rim speed (m/s): |v| + |w| half <= edge
    dv, dw = limits.max_linear_accel_mps2 * dt_s, limits.max_angular_accel_radps2 * dt_s
    v_lo, v_hi = max(-limits.max_linear_mps, prev_v - dv), min(limits.max_linear_mps, prev_v + dv)
    w_lo, w_hi = max(-limits.max_angular_radps, prev_w - dw), min(limits.max_angular_radps, prev_w + dw)
    v = min(max(target_v, v_lo), v_hi)
    w = min(max(target_w, w_lo), w_hi)
    if abs(v) + abs(w) * half <= edge + 1e-12:
        return v, w
    # 1) keep the turn rate, slow the linear speed as far as its window allows
    room = max(edge - abs(w) * half, 0.0)
    v = min(max(math.copysign(min(abs(v), room), v), v_lo), v_hi)
    if abs(v) + abs(w) * half <= edge + 1e-12:
        return v, w
    # 2) the linear speed is at its window's edge: the turn rate gives way
    room_w = max(edge - abs(v), 0.0) / half
    w = min(max(math.copysign(min(abs(w), room_w), w), w_lo), w_hi)
    if abs(v) + abs(w) * half > edge + 1e-9:  # previous twist was infeasible: scale down
        scale = edge / (abs(v) + abs(w) * half)
        v, w = v * scale, w * scale
    return v, w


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

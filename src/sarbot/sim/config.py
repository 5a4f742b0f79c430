"""Simulator parameters as validated pydantic models (unknown keys rejected). Defaults follow the TurtleBot3
Waffle (ROBOTIS e-Manual, turtlebot3_description) and DESIGN.md section 1."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Pos = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class WaffleConfig(_Model):
    """TurtleBot3 Waffle geometry, mass and drive limits."""

    wheel_radius_m: Pos = 0.033
    wheel_separation_m: Pos = 0.287
    wheel_width_m: Pos = 0.018
    tread_width_m: Pos = 0.006  # width of the tyre's contact with the floor
    footprint_x_m: tuple[float, float] = (-0.206, 0.075)  # rear and front edge, base_footprint frame
    footprint_width_m: Pos = 0.306
    height_m: Pos = 0.141
    mass_kg: Pos = 1.8
    max_linear_mps: Pos = 0.26
    max_angular_radps: Pos = 1.82
    max_linear_accel_mps2: Pos = 2.5
    max_angular_accel_radps2: Pos = 3.2
    motor_gain_nm_per_radps: Pos = 0.5  # velocity servo gain of the wheel actuators
    motor_torque_limit_nm: Pos = 1.5
    lidar_mount_m: tuple[float, float, float] = (-0.064, 0.0, 0.122)
    camera_mount_m: tuple[float, float, float] = (0.069, -0.047, 0.107)

    @model_validator(mode="after")
    def _footprint(self) -> WaffleConfig:
        rear, front = self.footprint_x_m
        if rear >= front:
            raise ValueError(f"footprint_x_m: the rear edge ({rear:g}) must lie behind the front edge ({front:g})")
        if self.wheel_width_m >= self.wheel_separation_m or self.tread_width_m > self.wheel_width_m:
            raise ValueError("the wheels (wheel_width_m, tread_width_m) must fit their separation and each other")
        return self


class LidarConfig(_Model):
    """LDS-01: 360 samples per turn, 0.12-3.5 m, 5 Hz, Gaussian range noise."""

    rate_hz: Pos = 5.0
    beams: Annotated[int, Field(ge=4, le=4096)] = 360
    range_min_m: Pos = 0.12
    range_max_m: Annotated[float, Field(gt=0, le=100)] = 3.5
    noise_sd_m: Annotated[float, Field(ge=0)] = 0.01

    @model_validator(mode="after")
    def _range_order(self) -> LidarConfig:
        if self.range_min_m >= self.range_max_m:
            raise ValueError(f"range_min_m ({self.range_min_m:g}) must be below range_max_m ({self.range_max_m:g})")
        return self


class OdometryConfig(_Model):
    """Wheel-encoder odometry: integrated from the simulated wheel joint angles, plus optional extra noise.

    ``heading_source: imu`` takes the heading increments from the Waffle's IMU gyro instead of the wheel
    difference (as the TurtleBot3's own odometry does with ``use_imu``): the base's yaw change per control tick (a
    gyro integrated at its own rate), plus the gyro's angle random walk (rate noise density, MPU-9250: 0.01 deg/s
    per sqrt(Hz)) and a constant residual bias drawn once per reset (after the start-up calibration)."""

    wheel_noise_frac: Annotated[float, Field(ge=0)] = 0.01  # SD of each encoder increment, fraction of it
    wheel_radius_error_frac: float = 0.0  # systematic calibration error of the odometry's wheel radius
    heading_source: Literal["wheels", "imu"] = "imu"
    gyro_noise_dps_sqrthz: Annotated[float, Field(ge=0)] = 0.01
    gyro_bias_sd_dps: Annotated[float, Field(ge=0)] = 0.005


class CameraConfig(_Model):
    """Forward RGB-D camera (the Waffle's RealSense): 640 x 480, 62 degrees horizontal FOV."""

    width_px: Annotated[int, Field(ge=16, le=4096)] = 640
    height_px: Annotated[int, Field(ge=16, le=4096)] = 480
    hfov_deg: Annotated[float, Field(gt=1, lt=179)] = 62.0
    near_m: Pos = 0.05
    far_m: Annotated[float, Field(gt=0, le=1000)] = 20.0
    shadows: bool = False
    reflections: bool = False
    # multisample anti-aliasing of the camera's offscreen buffer (MuJoCo's vis.quality.offsamples, its default 4).
    # Off: a software renderer draws a frame in half the time, the images differ along edges only, and depth is
    # the pixel centre's, as the back-projection assumes (docs/simulator.md); the top-down overview always has 4
    antialias_samples: Annotated[int, Field(ge=0, le=16)] = 0

    @model_validator(mode="after")
    def _clip_order(self) -> CameraConfig:
        if self.near_m >= self.far_m:
            raise ValueError(f"near_m ({self.near_m:g}) must be below far_m ({self.far_m:g})")
        return self


class FaultsConfig(_Model):
    """Sensor faults injected on purpose (all off by default), to see how the stack copes: per LiDAR beam, the
    chance of no valid reading (NaN) and of a spurious short return (dust, smoke); per scan, the chance that it never
    arrives (the stack keeps the previous one). Drawn from the simulator's seeded generator."""

    lidar_dropout_frac: Annotated[float, Field(ge=0, le=1)] = 0.0
    lidar_spurious_frac: Annotated[float, Field(ge=0, le=1)] = 0.0
    scan_drop_prob: Annotated[float, Field(ge=0, lt=1)] = 0.0


class SimConfig(_Model):
    # 500 Hz: a drive of turns and arcs lands within 3 mm of the same drive at 1 and 2 kHz (the step's own
    # error; tests/sim/test_driving.py), at half the cost; at 250 Hz the wheel contact changes (24 cm off)
    physics_hz: Annotated[float, Field(ge=100, le=20000)] = 500.0
    control_hz: Annotated[float, Field(ge=1, le=1000)] = 100.0
    robot: WaffleConfig = Field(default_factory=WaffleConfig)
    lidar: LidarConfig = Field(default_factory=LidarConfig)
    odometry: OdometryConfig = Field(default_factory=OdometryConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    faults: FaultsConfig = Field(default_factory=FaultsConfig)

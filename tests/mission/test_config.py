"""The mission's config tree: the SLAM's odometry heading model follows the robot's odometry."""

from sarbot.mission.config import MissionConfig, slam_config


def test_wheel_heading_gets_the_wheel_model_unless_set() -> None:
    assert slam_config(MissionConfig()).gyro_bias_memory_s > 0  # the Waffle's IMU heading: the gyro model
    wheels = MissionConfig.model_validate({"sim": {"odometry": {"heading_source": "wheels"}}})
    assert slam_config(wheels).gyro_bias_memory_s == 0.0
    assert slam_config(wheels).odom_trans_frac == wheels.slam.odom_trans_frac  # nothing else changes
    chosen = MissionConfig.model_validate(
        {"sim": {"odometry": {"heading_source": "wheels"}}, "slam": {"gyro_bias_memory_s": 12.0}}
    )
    assert slam_config(chosen).gyro_bias_memory_s == 12.0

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


def test_every_perception_setting_reaches_the_node() -> None:
    """Each perception key of the config tree that the node has is handed to it (a key left out of the mapping
    would be accepted by the config and then ignored)."""
    import dataclasses

    from sarbot.mission.config import PerceptionConfig, perception_params
    from sarbot.perception.node import PerceptionParams

    node_fields = {f.name for f in dataclasses.fields(PerceptionParams)}
    defaults = PerceptionConfig()
    checked = 0
    for name in PerceptionConfig.model_fields:
        value = getattr(defaults, name)
        if name not in node_fields or isinstance(value, str) or not isinstance(value, bool | int | float):
            continue
        changed = (not value) if isinstance(value, bool) else (value + 1 if isinstance(value, int) else value / 2)
        cfg = MissionConfig.model_validate({"perception": {name: changed}})
        assert getattr(perception_params(cfg), name) == changed, name
        checked += 1
    assert checked >= 10

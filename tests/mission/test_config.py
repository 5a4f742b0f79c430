"""The mission's config tree: the SLAM's odometry heading model follows the robot's odometry; every setting
reaches the component it is for."""

import dataclasses
from collections.abc import Callable

from sarbot.mission.config import (
    DwaConfig,
    MissionConfig,
    NavConfig,
    PerceptionConfig,
    nav_params,
    perception_params,
    slam_config,
)


def test_wheel_heading_gets_the_wheel_model_unless_set() -> None:
    assert slam_config(MissionConfig()).gyro_bias_memory_s > 0  # the Waffle's IMU heading: the gyro model
    wheels = MissionConfig.model_validate({"sim": {"odometry": {"heading_source": "wheels"}}})
    assert slam_config(wheels).gyro_bias_memory_s == 0.0
    assert slam_config(wheels).odom_trans_frac == wheels.slam.odom_trans_frac  # nothing else changes
    chosen = MissionConfig.model_validate(
        {"sim": {"odometry": {"heading_source": "wheels"}}, "slam": {"gyro_bias_memory_s": 12.0}}
    )
    assert slam_config(chosen).gyro_bias_memory_s == 12.0


def _changed(value: bool | int | float) -> bool | int | float:
    return (not value) if isinstance(value, bool) else (value + 1 if isinstance(value, int) else value / 2)


def _check_reaches(section: str, config_model: type, params_of: Callable[[MissionConfig], object]) -> int:
    """Each numeric or boolean key of a config section that its parameters object also has reaches it with a
    changed value; the number of keys checked."""
    target = params_of(MissionConfig())
    names = {f.name for f in dataclasses.fields(target)}  # type: ignore[arg-type]
    defaults = config_model()
    checked = 0
    for name in config_model.model_fields:
        value = getattr(defaults, name)
        if name not in names or not isinstance(value, bool | int | float):
            continue
        path = section.split(".")
        tree: dict[str, object] = {name: _changed(value)}
        for key in reversed(path):
            tree = {key: tree}
        got = getattr(params_of(MissionConfig.model_validate(tree)), name)
        assert got == _changed(value), f"{section}.{name}"
        checked += 1
    return checked


def test_every_setting_reaches_its_component() -> None:
    """Each perception, navigation and DWA key of the config tree that its component has is handed to it (a key
    left out of the mapping would be accepted by the config and then ignored)."""
    assert _check_reaches("perception", PerceptionConfig, perception_params) >= 10
    assert _check_reaches("nav", NavConfig, nav_params) >= 10
    assert _check_reaches("nav.dwa", DwaConfig, lambda c: nav_params(c).dwa) >= 5

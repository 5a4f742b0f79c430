"""The mission's config tree: the SLAM's odometry heading model follows the robot's odometry; every setting
reaches the component it is for."""

import dataclasses
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from sarbot.explore.strategies import make_strategy
from sarbot.mission.config import (
    ConfigError,
    DwaConfig,
    MissionConfig,
    NavConfig,
    PerceptionConfig,
    check_strategy_options,
    explorer_params,
    load_config,
    nav_params,
    perception_params,
    slam_config,
)
from tests.core.test_plugins import STRATEGY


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


PLUGIN = STRATEGY.format(name="config-plugin-test")


def test_plugins_load_from_the_config_relative_to_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "lab").mkdir()
    (tmp_path / "lab" / "mine.py").write_text(PLUGIN)
    cfg_path = tmp_path / "lab" / "my.yaml"
    # the plugin's strategy option is checked against the plugin's class, which the config itself loads
    cfg_path.write_text("plugins: [mine.py]\nexplore:\n  strategy_options: {reach_m: 3.5}\n")
    monkeypatch.chdir(tmp_path)
    cfg = load_config(cfg_path)
    assert cfg.plugins == [str((tmp_path / "lab" / "mine.py").resolve())]
    check_strategy_options(cfg, "config-plugin-test")
    strategy = make_strategy("config-plugin-test", explorer_params(cfg, "config-plugin-test").strategy_options)
    assert strategy.reach_m == 3.5  # type: ignore[attr-defined]
    # a run folder's config.yaml (the resolved config under "mission") loads as it was
    saved = tmp_path / "config.yaml"
    saved.write_text(yaml.safe_dump({"mission": cfg.model_dump(mode="json")}))
    assert load_config(saved) == cfg


def test_strategy_options_and_plugins_errors_name_the_field(tmp_path: Path) -> None:
    cfg = MissionConfig.model_validate({"explore": {"strategy_options": {"hysteresis": 2.0, "hysterisis": 2.0}}})
    with pytest.raises(ConfigError, match=r"explore\.strategy_options: hysterisis: not a setting of strategy 'gain'"):
        check_strategy_options(cfg, "gain")
    assert make_strategy("gain", explorer_params(cfg, "gain").strategy_options).hysteresis == 2.0  # type: ignore[attr-defined]
    bad = tmp_path / "bad.yaml"
    bad.write_text("plugins: [missing.py]\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: plugins: plugin .*missing\.py: no such file"):
        load_config(bad)
    bad.write_text("plugins: missing.py\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: plugins: a list"):
        load_config(bad)

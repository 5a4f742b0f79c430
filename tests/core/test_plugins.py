"""Plugins: files and modules that register strategies, loaded once per process; entry points; clear errors."""

import importlib.metadata
import sys
from pathlib import Path

import pytest

from sarbot.core import plugins
from sarbot.core.plugins import PluginError, load_plugins
from sarbot.explore.strategies import strategy_class, strategy_names

STRATEGY = """
from sarbot.explore.strategies import StrategyBase, register_strategy

@register_strategy("{name}")
class Mine(StrategyBase):
    reach_m = 2.0

    def choose(self, ctx):
        return None
"""


def test_a_file_registers_its_strategy_once(tmp_path: Path) -> None:
    path = tmp_path / "mine.py"
    path.write_text(STRATEGY.format(name="plugin-file-test"))
    assert "plugin-file-test" not in strategy_names()
    assert load_plugins([str(path)], entry_points=False) == [str(path)]
    assert "plugin-file-test" in strategy_names()
    assert strategy_class("plugin-file-test").reach_m == 2.0  # type: ignore[attr-defined]
    # loaded again (the same spec or the same file by another name): nothing runs twice, so no duplicate name
    assert load_plugins([str(path)], entry_points=False) == []
    load_plugins([str(tmp_path / "." / "mine.py")], entry_points=False)
    assert plugins.loaded_plugins().count(str(path)) == 1


def test_a_module_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "lab_strategies_for_test.py").write_text(STRATEGY.format(name="plugin-module-test"))
    monkeypatch.syspath_prepend(str(tmp_path))
    load_plugins(["lab_strategies_for_test"], entry_points=False)
    assert "plugin-module-test" in strategy_names()


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        (None, "no such file"),
        ("def broken(:\n", "SyntaxError"),
        ("raise RuntimeError('no licence')\n", "RuntimeError: no licence"),
        (STRATEGY.format(name="gain"), "strategy 'gain' is already registered"),
    ],
)
def test_a_bad_plugin_is_named(tmp_path: Path, source: str | None, needle: str) -> None:
    path = tmp_path / "bad_plugin.py"
    if source is not None:
        path.write_text(source)
    with pytest.raises(PluginError) as err:
        load_plugins([str(path)], entry_points=False)
    assert str(path) in str(err.value) and needle in str(err.value)
    assert not any(m.startswith("sarbot_plugin_bad_plugin_") for m in sys.modules)  # nothing half-loaded stays


def test_unknown_module_is_named() -> None:
    with pytest.raises(PluginError, match="no_such_sarbot_plugin: ModuleNotFoundError"):
        load_plugins(["no_such_sarbot_plugin"], entry_points=False)


def test_entry_points_are_loaded_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "lab_entry_point_for_test.py").write_text(STRATEGY.format(name="plugin-entry-test"))
    monkeypatch.syspath_prepend(str(tmp_path))
    good = importlib.metadata.EntryPoint("lab", "lab_entry_point_for_test", plugins.ENTRY_POINT_GROUP)
    bad = importlib.metadata.EntryPoint("zzz-broken", "no_such_module_either", plugins.ENTRY_POINT_GROUP)
    eps = [good]

    def entry_points(group: str) -> list[importlib.metadata.EntryPoint]:
        assert group == "sarbot.plugins"
        return eps

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    assert load_plugins() == ["entry point lab (lab_entry_point_for_test)"]
    assert "plugin-entry-test" in strategy_names()
    assert load_plugins() == []
    eps.append(bad)
    with pytest.raises(PluginError, match="entry point zzz-broken"):
        load_plugins()

"""Plugins: code outside sarbot that registers its own exploration strategies, planners, controllers or fire
detectors with the registries (``register_strategy``, ``register_planner``, ``register_controller``,
``register_fire_detector``), found in two ways:

- installed packages that declare an entry point in the group ``sarbot.plugins`` (the usual way to ship one:
  ``[project.entry-points."sarbot.plugins"] my_lab = "my_lab.sarbot_plugin"`` in its pyproject.toml);
- modules named by the user: a Python file path (``my_strategy.py``) or an importable module name
  (``my_lab.strategies``), from ``sarbot run --plugin`` or a config file's ``plugins`` list.

Loading a plugin imports it once per process; its module-level ``@register_...`` decorators do the rest.
docs/extending.md shows how to write one.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path

ENTRY_POINT_GROUP = "sarbot.plugins"

_loaded: set[str] = set()  # what this process has loaded: entry points by name, modules by their spec


class PluginError(Exception):
    """A plugin that cannot be loaded; the message names it and says why."""


def loaded_plugins() -> list[str]:
    """What this process has loaded, sorted."""
    return sorted(_loaded)


def is_path(spec: str) -> bool:
    """A plugin given as a file (``*.py`` or any path with a separator), not as a module name."""
    return spec.endswith(".py") or "/" in spec or "\\" in spec


def load_plugins(specs: Sequence[str] = (), entry_points: bool = True) -> list[str]:
    """Import the installed entry points (with ``entry_points``) and the named plugins, each once per process,
    in that order; return what was newly loaded. Raises :class:`PluginError` naming the plugin that failed."""
    new: list[str] = []
    if entry_points:
        for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            key = f"entry point {ep.name} ({ep.value})"
            if key in _loaded:
                continue
            try:
                ep.load()
            except Exception as exc:  # a plugin's own error, whatever it is, is reported as the plugin's
                raise PluginError(f"plugin {key}: {type(exc).__name__}: {exc}") from None
            _loaded.add(key)
            new.append(key)
    for spec in specs:
        if spec in _loaded:
            continue
        _import(spec)
        _loaded.add(spec)
        new.append(spec)
    return new


def _import(spec: str) -> None:
    try:
        if not is_path(spec):
            importlib.import_module(spec)
            return
        path = Path(spec).expanduser().resolve()
        if not path.is_file():
            raise PluginError(f"plugin {spec}: no such file")
        # one module per file, named after its path, so that a file loaded twice is one module
        name = f"sarbot_plugin_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        if name in sys.modules:
            return
        module_spec = importlib.util.spec_from_file_location(name, path)
        if module_spec is None or module_spec.loader is None:
            raise PluginError(f"plugin {spec}: not a Python module")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module
        try:
            module_spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    except PluginError:
        raise
    except SystemExit as exc:  # a plugin may not end sarbot, silently or with a code of its own
        raise PluginError(f"plugin {spec}: called sys.exit({exc.code!r}) while loading") from None
    except Exception as exc:
        raise PluginError(f"plugin {spec}: {type(exc).__name__}: {exc}") from None


def plugin_in_traceback(exc: BaseException) -> str | None:
    """The loaded plugin (as it was named when loaded) whose code raised ``exc``: the innermost frame of the
    traceback that lies in a plugin's file or module; None when no plugin's code is on it."""
    import traceback

    files: dict[str, str] = {}
    for spec in _loaded:
        if is_path(spec):
            files[str(Path(spec).expanduser().resolve())] = spec
            continue
        mod = sys.modules.get(spec.split(":")[-1]) or sys.modules.get(spec)
        path = getattr(mod, "__file__", None)
        if path:
            base = Path(path).resolve()
            files[str(base.parent if base.name == "__init__.py" else base)] = spec
    for frame in reversed(traceback.extract_tb(exc.__traceback__)):
        f = Path(frame.filename).resolve()
        for known, spec in files.items():
            if str(f) == known or str(f).startswith(known + "/"):
                return spec
    return None

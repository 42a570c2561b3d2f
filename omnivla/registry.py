"""Name -> class registries for every plugin kind.

A Hydra option names its plugin (``plugin: thermal``) and its parameters; the core builds it here, so the
config and the code can never disagree on what exists. Built-in plugins live in the ``omnivla_plugins``
package; third-party packages register through the ``omnivla.plugins`` entry-point group. Both are loaded
lazily on first use, so importing :mod:`omnivla` stays cheap.
"""

from __future__ import annotations

import importlib
import logging
import pkgutil
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "omnivla.plugins"
BUILTIN_PACKAGE = "omnivla_plugins"


class UnknownPluginError(KeyError):
    """Raised for a plugin name nobody registered; the message lists the names that exist."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0])


class Registry:
    """Maps plugin names to classes for one kind of plugin (sensor, segmenter, backbone, prompter)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._classes: dict[str, type] = {}

    def register(self, name: str) -> Callable[[type], type]:
        """Class decorator: ``@SENSORS.register("thermal")``."""

        def decorator(cls: type) -> type:
            existing = self._classes.get(name)
            if existing is not None and existing is not cls:
                qual = f"{existing.__module__}.{existing.__qualname__}"
                raise ValueError(f"{self.kind} plugin '{name}' is already registered by {qual}")
            self._classes[name] = cls
            cls.registry_name = name
            return cls

        return decorator

    def get(self, name: str) -> type:
        load_plugins()
        try:
            return self._classes[name]
        except KeyError:
            raise UnknownPluginError(
                f"unknown {self.kind} plugin '{name}'; registered {self.kind} plugins: "
                f"{', '.join(self.names()) or '(none)'}"
            ) from None

    def build(self, name: str, **params: Any) -> Any:
        """Instantiate plugin ``name`` with ``params`` (the option's YAML without the ``plugin`` key)."""
        return self.get(name)(**params)

    def build_option(self, option: Any, where: str) -> Any:
        """Build from a config option ``{plugin: name, **params}``; ``where`` names the config key."""
        params = dict(option)
        if "plugin" not in params:
            raise KeyError(f"config '{where}' has no 'plugin' key naming the {self.kind} plugin to build")
        return self.build(params.pop("plugin"), **params)

    def names(self) -> list[str]:
        load_plugins()
        return sorted(self._classes)

    def __contains__(self, name: str) -> bool:
        load_plugins()
        return name in self._classes


def build_plugin(registry: Registry, option: Any, where: str) -> Any:
    """``registry.build_option(option, where)``: one configured component from its Hydra option."""
    return registry.build_option(option, where)


SENSORS = Registry("sensor")
SEGMENTERS = Registry("segmenter")
BACKBONES = Registry("backbone")
PROMPTERS = Registry("prompter")
#: ``data.kind`` -> a function ``(data_cfg, sensor_cfg) -> DatasetSource`` (``omnivla.data.sources``)
DATA_SOURCES = Registry("data source")

_loaded = False


def _import_package_tree(package_name: str) -> None:
    """Import a plugin package, its kind packages and each plugin in them (a module or a package).

    Dropping ``plugins/sensors/lidar.py`` is enough to register it. A plugin package's own submodules
    (e.g. ``backbones/smolvla/modeling_omnivla_smolvla.py``) are not imported here, so heavy code loads only
    when used.
    """
    package = importlib.import_module(package_name)
    for kind in pkgutil.iter_modules(getattr(package, "__path__", []), prefix=f"{package_name}."):
        module = importlib.import_module(kind.name)
        for plugin in pkgutil.iter_modules(getattr(module, "__path__", []), prefix=f"{kind.name}."):
            importlib.import_module(plugin.name)


def load_plugins() -> None:
    """Import the built-in plugins and every ``omnivla.plugins`` entry point (once)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    _import_package_tree(BUILTIN_PACKAGE)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.value.split(":")[0] == BUILTIN_PACKAGE:
            continue
        try:
            target = ep.load()
        except Exception as exc:  # a broken third-party plugin must not take the framework down
            log.warning("could not load omnivla plugin entry point %s (%s): %s", ep.name, ep.value, exc)
            continue
        if hasattr(target, "__path__"):
            _import_package_tree(target.__name__)

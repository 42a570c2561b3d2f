"""A simulated sensor's rig: the plugin arguments that change its raw frames, and the version of the code
that simulates it. Simulated datasets are keyed by both, so data made with another board, camera model,
array geometry or ``simulate()`` is never reused, and evaluation can rebuild the rig a policy trained on.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from omnivla.config_utils import plain
from omnivla.registry import SENSORS


def sim_rig(name: str, params: Mapping[str, Any] | None) -> dict[str, Any]:
    """The configured sensor ``name`` (``{plugin, **arguments}``) without the arguments that only change how
    frames are read and shown (the plugin class's ``view_only``: colormap range, calibration, ...)."""
    params = dict(plain(params or {}))
    plugin = str(params.pop("plugin", name))
    view_only = getattr(SENSORS.get(plugin), "view_only", frozenset())
    return {"plugin": plugin} | {k: v for k, v in sorted(params.items()) if k not in view_only}


def simulated_rigs(
    configured: Mapping[str, Any] | None,
    data_sensors: Sequence[str],
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """The rig of every sensor a simulator records: the configured sensors' rigs, each other sensor of
    ``data_sensors`` at its plugin's defaults, then ``overrides`` (``data.sensor_params``) on top."""
    configured = dict(plain(configured or {}))
    rigs = {name: {"plugin": name} for name in data_sensors}
    rigs |= {name: sim_rig(name, params) for name, params in configured.items()}
    for name, extra in plain(overrides or {}).items():
        if name not in rigs:
            raise ValueError(
                f"data.sensor_params names sensor '{name}', which is not simulated "
                f"(simulated: {sorted(rigs)})"
            )
        rigs[name] = rigs[name] | dict(extra)
    return rigs


def build_rig(name: str, rig: Mapping[str, Any]):
    """The sensor plugin of ``rig`` (as :func:`simulated_rigs` gives it)."""
    params = dict(rig)
    return SENSORS.build(str(params.pop("plugin", name)), **params)


def code_version(plugins: Iterable[str], modules: Iterable[str] = ()) -> dict[str, str]:
    """Hash of the source of each sensor plugin's module (with the project modules it uses) and of each
    simulator module (a package: all its ``.py`` files): a changed ``simulate()``, forward model or scene
    gives another dataset."""
    files: dict[str, list[Path]] = {}
    for plugin in sorted(set(plugins)):
        files[f"sensor:{plugin}"] = _module_files(inspect.getmodule(SENSORS.get(plugin)))
    for name in modules:
        module = importlib.import_module(name)
        path = Path(inspect.getfile(module))
        files[name] = sorted(path.parent.rglob("*.py")) if path.name == "__init__.py" else [path]
    return {
        key: hashlib.sha1(b"".join(p.read_bytes() for p in paths)).hexdigest()[:10]
        for key, paths in files.items()
    }


def _module_files(module) -> list[Path]:
    """The module's file and those of the project modules it takes names from (its forward model, e.g.
    ``omnivla.sensors.fmcw`` for the radar), so a change there is a change of the simulation code."""
    used = {module.__name__}
    for value in vars(module).values():
        source = getattr(value, "__module__", None) if not inspect.ismodule(value) else value.__name__
        if isinstance(source, str) and source.startswith(("omnivla.", "omnivla_plugins.")):
            used.add(source)
    return sorted({Path(inspect.getfile(importlib.import_module(name))) for name in used})

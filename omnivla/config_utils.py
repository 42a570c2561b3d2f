"""Config containers as plain Python, for validation, hashing and JSON."""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Any


def plain(data: Any) -> Any:
    """Mapping/sequence containers -> plain dict/list, recursively; other values unchanged.

    An OmegaConf node (DictConfig/ListConfig) becomes ``OmegaConf.to_container(node, resolve=True)``; any
    other mapping a dict with ``str`` keys, any other sequence but ``str``/``bytes`` a list.
    """
    omegaconf = sys.modules.get("omegaconf")  # not imported: no value can be an OmegaConf node
    if omegaconf is not None and isinstance(data, omegaconf.DictConfig | omegaconf.ListConfig):
        return omegaconf.OmegaConf.to_container(data, resolve=True)
    if isinstance(data, Mapping):
        return {str(k): plain(v) for k, v in data.items()}
    if isinstance(data, Sequence) and not isinstance(data, str | bytes):
        return [plain(v) for v in data]
    return data


def sensor_selection_name(choice: Any, names: Sequence[str]) -> str:
    """The run-name part for the configured sensors: the ``sensor`` option chosen (``thermal``, ``all``), or,
    for a list selection such as ``sensor=[thermal,depth]`` (no single option), the names joined by ``+``."""
    if isinstance(choice, str) and choice not in ("", "None"):
        return choice
    return "+".join(str(n) for n in names) or "nosensor"


def register_resolvers() -> None:
    """OmegaConf resolvers the configs use (``${omnivla.sensors:...}``); registering twice is harmless."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("omnivla.sensors"):
        OmegaConf.register_new_resolver("omnivla.sensors", sensor_selection_name)

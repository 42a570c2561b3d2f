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

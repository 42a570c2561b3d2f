"""User paths from configs and the command line: ``~`` and environment variables expanded in one place.

Hydra's override parser takes ``~`` only inside quotes (``'backbone.pretrained="~/w/smolvla"'``), and nothing
expands it afterwards; every path a user gives (pretrained folders, data roots, calibration and board files,
checkpoints) goes through :func:`user_path` so ``~/w``, ``$HOME/w`` and ``${WEIGHTS}/w`` all work.
A hub id such as ``lerobot/smolvla_base`` passes through unchanged.
"""

from __future__ import annotations

import os
import re

_UNSET_VARIABLE = re.compile(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)")


def user_path(text: str | os.PathLike, field: str = "path") -> str:
    """``text`` with ``~`` and ``$VAR`` / ``${VAR}`` expanded; a variable that is not set is an error naming
    ``field``, never a literal ``$VAR`` folder."""
    expanded = os.path.expandvars(os.path.expanduser(os.fspath(text)))
    unset = _UNSET_VARIABLE.findall(expanded)
    if unset:
        raise ValueError(
            f"{field}: '{text}' uses the environment variable(s) {', '.join(sorted(set(unset)))}, "
            "which are not set"
        )
    return expanded


def optional_user_path(text: str | os.PathLike | None, field: str = "path") -> str | None:
    """:func:`user_path`, with ``None`` (and an empty string) kept as ``None``."""
    return user_path(text, field) if text else None

"""Sensor hardware descriptions (antenna/microphone geometry, chirp profile, camera) from YAML.

A board is named (a file ``omnivla/sensors/boards/<name>.yaml`` shipped with the package) or given as a path
to such a file. Positions may be in metres (``positions_unit: m``) or in wavelengths at the centre
frequency (``positions_unit: wavelength``, radar only); :func:`positions_m` converts.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from omnivla.paths import user_path

BOARDS_DIR = Path(__file__).with_name("boards")
#: the synthetic rig's azimuth-elevation grid (radar and microphone array); a board file may set its own
SYNTHETIC_GRID = {
    "az_min_deg": -40.0,
    "az_max_deg": 40.0,
    "n_az": 32,
    "el_min_deg": -40.0,
    "el_max_deg": 40.0,
    "n_el": 16,
}


def grid_extent(fields: Mapping[str, Any]) -> list[float]:
    """(azimuth min, max, elevation min, max) in degrees: what an angular calibration was fitted for."""
    return [float(fields[k]) for k in ("az_min_deg", "az_max_deg", "el_min_deg", "el_max_deg")]


def board_names() -> list[str]:
    return sorted(p.stem for p in BOARDS_DIR.glob("*.yaml"))


def load_board(name_or_path: str | Path, kind: str) -> dict[str, Any]:
    """The board mapping; errors name the board and the field. ``kind`` is radar | microphones | thermal."""
    text = str(name_or_path)
    path = Path(user_path(text, "board")) if text.endswith((".yaml", ".yml")) else BOARDS_DIR / f"{text}.yaml"
    if not path.is_file():
        raise ValueError(
            f"board: '{text}' is neither a shipped board ({', '.join(board_names())}) nor a YAML file"
        )
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"board '{path}': expected a YAML mapping, got {type(data).__name__}")
    if data.get("kind") != kind:
        raise ValueError(f"board '{path}': field 'kind' must be '{kind}', got {data.get('kind')!r}")
    return {k: v for k, v in data.items() if k != "kind"}


def layered(
    given: Mapping[str, Any], board: Mapping[str, Any], defaults: Mapping[str, Any]
) -> dict[str, Any]:
    """Each field of ``defaults``: the explicit argument (``given``, not None), else the board file's value,
    else the plugin's default. Every sensor resolves its rig by this one rule."""
    return {
        key: given[key] if given.get(key) is not None else board.get(key, default)
        for key, default in defaults.items()
    }


def positions_m(value: Any, unit: str, wavelength: float | None, field: str) -> np.ndarray:
    """(K, 2) float64 metres from a list of [x, y] in ``unit`` (m | wavelength)."""
    pos = np.asarray(value, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2 or not np.isfinite(pos).all():
        raise ValueError(f"{field}: expected a list of finite [x, y] pairs, got shape {pos.shape}")
    if unit == "m":
        return pos
    if unit == "wavelength" and wavelength is not None:
        return pos * wavelength
    raise ValueError(f"positions_unit: expected 'm' or 'wavelength' (radar), got {unit!r}")

"""PNG contact sheets: what the policy sees, so a person can check calibration and masks at a glance."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

TITLE_H = 18


def contact_sheet(rows: Sequence[Sequence[np.ndarray]], titles: Sequence[str], scale: int = 3) -> np.ndarray:
    """Grid of uint8 RGB tiles (rows x columns, equal sizes), nearest-upscaled, with a title per column."""
    if not rows or not rows[0]:
        raise ValueError("contact_sheet needs at least one row with one image")
    if any(len(r) != len(titles) for r in rows):
        raise ValueError(f"every row needs {len(titles)} images, one per title")
    h, w = rows[0][0].shape[:2]
    tile_h, tile_w = h * scale, w * scale
    gap = 4
    sheet = np.full(
        (TITLE_H + len(rows) * (tile_h + gap), len(titles) * (tile_w + gap), 3), 255, dtype=np.uint8
    )
    for c, title in enumerate(titles):
        x = c * (tile_w + gap)
        cv2.putText(sheet, title[:24], (x + 2, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for r, row in enumerate(rows):
        for c, image in enumerate(row):
            if image.shape[:2] != (h, w):
                raise ValueError(f"tile ({r}, {c}) is {image.shape[:2]}, expected {(h, w)}")
            tile = cv2.resize(image, (tile_w, tile_h), interpolation=cv2.INTER_NEAREST)
            y, x = TITLE_H + r * (tile_h + gap), c * (tile_w + gap)
            sheet[y : y + tile_h, x : x + tile_w] = tile
    return sheet


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def pick_frames(total: int, n: int) -> list[int]:
    """``n`` frame indices spread evenly over the dataset (all of them when it is smaller)."""
    if n <= 0:
        raise ValueError(f"--frames must be >= 1, got {n}")
    return sorted(set(np.linspace(0, total - 1, num=min(n, total)).round().astype(int).tolist()))

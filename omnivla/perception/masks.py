"""Mask post-processing shared by the segmenters: small-region removal, dilation, box rasters."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np


def remove_small_regions(mask: np.ndarray, min_area: int) -> np.ndarray:
    """Drop 8-connected regions under ``min_area`` pixels (segmentation speckle)."""
    if min_area <= 0 or not mask.any():
        return mask
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, dtype=bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return keep[labels]


def dilate(mask: np.ndarray, pixels: int) -> np.ndarray:
    """Grow the mask by ``pixels`` (an elliptical kernel), so the sensor overlay covers object edges."""
    if pixels <= 0 or not mask.any():
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pixels + 1, 2 * pixels + 1))
    return cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)


def clean(mask: np.ndarray, min_area: int = 0, dilate_px: int = 0) -> np.ndarray:
    return dilate(remove_small_regions(mask, min_area), dilate_px)


def box_mask(boxes: Sequence[Sequence[float]], hw: tuple[int, int], fractions: bool = True) -> np.ndarray:
    """bool (H, W) union of ``[x0, y0, x1, y1]`` boxes, in fractions of the frame or in pixels."""
    h, w = hw
    mask = np.zeros((h, w), dtype=bool)
    for i, box in enumerate(boxes):
        if len(box) != 4:
            raise ValueError(f"box {i} must be [x0, y0, x1, y1], got {list(box)}")
        x0, y0, x1, y1 = (float(v) for v in box)
        if fractions:
            x0, x1, y0, y1 = x0 * w, x1 * w, y0 * h, y1 * h
        if x1 <= x0 or y1 <= y0:
            raise ValueError(f"box {i} {list(box)} is empty: it needs x1 > x0 and y1 > y0")
        c0, c1 = int(np.clip(np.floor(x0), 0, w)), int(np.clip(np.ceil(x1), 0, w))
        r0, r1 = int(np.clip(np.floor(y0), 0, h)), int(np.clip(np.ceil(y1), 0, h))
        mask[r0:r1, c0:c1] = True
    return mask

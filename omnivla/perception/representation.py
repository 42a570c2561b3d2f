"""The three image representations of the paper's ablation, one implementation for every caller.

``rgb``: RGB cameras only (VLA-RGB). ``raw``: plus the calibrated, colormapped sensor image (VLA-RAW).
``masked``: plus the sensor-masked image of eq. 3 (OmniVLA):
``out = mask * (alpha * sensor + (1 - alpha) * rgb) + (1 - mask) * rgb``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Literal

import cv2
import numpy as np

from omnivla.sensors.calibration import Box

Mode = Literal["rgb", "raw", "masked"]
MODES: tuple[str, ...] = ("rgb", "raw", "masked")


def mask_box(mask: np.ndarray) -> Box | None:
    """(rows, cols) slices of the mask's bounding box, None for an empty mask: eq. 3 changes nothing outside
    it, so only that region needs a sensor image."""
    m = np.ascontiguousarray(mask).view(np.uint8)
    x, y, w, h = cv2.boundingRect(m)
    if w == 0 or h == 0:
        return None
    return slice(y, y + h), slice(x, x + w)


def check_alpha(alpha: float) -> float:
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    return float(alpha)


def blend_into(out: np.ndarray, sensor: np.ndarray, mask: np.ndarray, alpha: float) -> None:
    """Eq. 3 in place: ``out`` holds the RGB pixels (a frame or a region of one), the masked ones get the
    sensor's. Alpha = 1 copies (exact, no rounding); else rint(alpha * sensor + (1 - alpha) * rgb)."""
    if alpha == 1.0:  # cv2.copyTo: the same pixels as np.where(mask, sensor, rgb), ~10x faster
        res = cv2.copyTo(np.ascontiguousarray(sensor), np.ascontiguousarray(mask).view(np.uint8), out)
        if res is not out:  # OpenCV wrote into a copy (a layout it cannot wrap): bring the pixels back
            out[...] = res
        return
    mixed = alpha * sensor[mask].astype(np.float64) + (1.0 - alpha) * out[mask].astype(np.float64)
    out[mask] = np.clip(np.rint(mixed), 0, 255).astype(np.uint8)


def blend(rgb: np.ndarray, sensor: np.ndarray, mask: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. 3 on uint8 images. With alpha = 1 (the paper's default) the result is exact, no rounding.

    Only the mask's bounding box is touched: outside it the result is the RGB frame."""
    alpha = check_alpha(alpha)
    return _blend_region(rgb, sensor.__getitem__, mask, alpha, mask_box(mask))


def _blend_region(
    rgb: np.ndarray,
    region: Callable[[Box], np.ndarray],
    mask: np.ndarray,
    alpha: float,
    box: Box | None,
) -> np.ndarray:
    """Eq. 3 with the sensor's pixels given only inside the mask's bounding box ``box`` (``region(box)``)."""
    out = rgb.copy()
    if box is not None:
        blend_into(out[box], region(box), mask[box], alpha)
    return out


def masked_image(
    name: str,
    rgb: np.ndarray,
    masks: Mapping[str, np.ndarray],
    alpha: float | Mapping[str, float],
    check: Callable[[np.ndarray], None],
    region: Callable[[Box], np.ndarray],
    box_of: Callable[[np.ndarray], Box | None] = mask_box,
) -> np.ndarray:
    """Sensor ``name``'s sensor-masked image (eq. 3), shared by :func:`compose` and
    :func:`omnivla.perception.roi.compose_masked`: its mask (KeyError when there is none), ``check(mask)``,
    its alpha (checked), then the RGB frame with ``region(box)`` blended inside ``box = box_of(mask)``."""
    if name not in masks:
        raise KeyError(f"no mask for sensor '{name}' (masks for: {sorted(masks)})")
    mask = masks[name]
    check(mask)
    a = check_alpha(float(alpha[name] if isinstance(alpha, Mapping) else alpha))
    return _blend_region(rgb, region, mask, a, box_of(mask))


def check_rgb(rgb: np.ndarray) -> None:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")


def check_frame_mask(name: str, rgb: np.ndarray, mask: np.ndarray) -> None:
    if mask.dtype != np.bool_ or mask.shape != rgb.shape[:2]:
        raise ValueError(
            f"mask '{name}' must be bool {rgb.shape[:2]} like the RGB frame, got {mask.dtype} {mask.shape}"
        )


def _check(name: str, rgb: np.ndarray, image: np.ndarray, mask: np.ndarray | None) -> None:
    if image.shape != rgb.shape or image.dtype != np.uint8:
        raise ValueError(
            f"sensor image '{name}' must be uint8 {rgb.shape} like the RGB frame, "
            f"got {image.dtype} {image.shape}"
        )
    if mask is not None:
        check_frame_mask(name, rgb, mask)


def compose(
    mode: Mode,
    rgb: np.ndarray,
    sensor_images: Mapping[str, np.ndarray],
    masks: Mapping[str, np.ndarray],
    alpha: float | Mapping[str, float] = 1.0,
) -> dict[str, np.ndarray]:
    """Images per sensor for ``mode`` (empty for ``rgb``); ``rgb`` uint8 (H,W,3), masks bool (H,W)."""
    if mode not in MODES:
        raise ValueError(f"unknown representation '{mode}'; expected one of {', '.join(MODES)}")
    check_rgb(rgb)
    if mode == "rgb":
        return {}
    out = {}
    for name, image in sensor_images.items():
        if mode == "raw":
            _check(name, rgb, image, None)
            out[name] = image
            continue
        check = functools.partial(_check, name, rgb, image)
        out[name] = masked_image(name, rgb, masks, alpha, check, image.__getitem__)
    return out

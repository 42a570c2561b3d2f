"""What every calibration form shares: the region type, errors, field checks and NaN-aware resampling."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import cv2
import numpy as np

INTERPOLATION = {"linear": cv2.INTER_LINEAR, "nearest": cv2.INTER_NEAREST}


#: a region of the RGB frame: (rows, cols) slices with integer bounds inside the frame and step 1
Box = tuple[slice, slice]


def check_box(box: Box, hw: tuple[int, int]) -> Box:
    """``box`` as (rows, cols) slices with explicit, non-empty bounds inside an (H, W) frame."""
    if len(box) != 2 or not all(isinstance(s, slice) for s in box):
        raise ValueError(f"box must be (rows, cols) slices, got {box!r}")
    out = []
    for s, n in zip(box, hw, strict=True):
        start, stop, step = s.indices(n)
        if step != 1 or stop <= start:
            raise ValueError(f"box {box!r} must be a non-empty region of step 1 inside {tuple(hw)}")
        out.append(slice(start, stop))
    return out[0], out[1]


def box_is_full(box: Box, hw: tuple[int, int]) -> bool:
    rows, cols = check_box(box, hw)
    return rows == slice(0, hw[0]) and cols == slice(0, hw[1])


MIN_SUPPORT = 0.5 - 1e-4


def normalised_warp(src: np.ndarray, warp: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """NaN-aware resampling: ``warp`` (a float32 image -> its resampled float32 image) applied to the finite
    values (NaN/Inf as 0) and to their validity mask; each output pixel is their ratio where at least
    :data:`MIN_SUPPORT` of its support is valid, else NaN. NaN never bleeds into valid pixels."""
    valid = np.isfinite(src).astype(np.float32)
    num = np.where(valid > 0, src, 0.0).astype(np.float32)
    num_w = warp(num)
    den_w = warp(valid)
    out = np.full(num_w.shape, np.nan, dtype=np.float32)
    ok = den_w >= MIN_SUPPORT
    out[ok] = num_w[ok] / den_w[ok]
    return out


class CalibrationError(ValueError):
    """An invalid or missing calibration field; the message names the source (file) and the field."""


class CalibrationFileNotFoundError(CalibrationError, FileNotFoundError):
    """The calibration file does not exist (catchable as FileNotFoundError or CalibrationError)."""


@runtime_checkable
class Calibration(Protocol):
    """A calibration form: maps a sensor's map into the RGB frame (``region``: only that box of it).

    Raster forms (rotate-crop, homography) implement ``apply(values, image_hw, box=None)`` on the displayed
    sensor image; angular forms may implement ``apply_map(sensor_map, image_hw, box=None)`` instead, which
    :func:`omnivla.sensors.calibration.apply_calibration` prefers.
    """

    interpolation: str

    def apply(self, values: np.ndarray, image_hw: tuple[int, int], box: Box | None = None) -> np.ndarray: ...


def number(value: Any, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise CalibrationError(f"{source}: field '{field}' must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise CalibrationError(f"{source}: field '{field}' must be finite, got {value!r}")
    return float(value)


def check_interpolation(value: Any, source: str) -> str:
    if value not in INTERPOLATION:
        raise CalibrationError(
            f"{source}: field 'interpolation' must be one of {sorted(INTERPOLATION)}, got {value!r}"
        )
    return str(value)


def matrix_field(value: Any, shape: tuple[int, ...], name: str, where: str) -> np.ndarray:
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"{where}: field '{name}' must be a {shape} array of numbers, got {value!r}"
        ) from None
    if m.shape != shape or not np.isfinite(m).all():
        raise CalibrationError(f"{where}: field '{name}' must be a finite {shape} array, got shape {m.shape}")
    return m


def hw_field(value: Any, name: str, where: str) -> tuple[int, int]:
    hw = matrix_field(value, (2,), name, where)
    if np.any(hw < 1) or np.any(hw != np.round(hw)):
        raise CalibrationError(
            f"{where}: field '{name}' must be [rows, cols] positive integers, got {value!r}"
        )
    return int(hw[0]), int(hw[1])


def pixel_scale(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """3x3 taking pixel coordinates (centres at integers) at size src_hw to the same points at dst_hw."""
    sx, sy = dst_hw[1] / src_hw[1], dst_hw[0] / src_hw[0]
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])

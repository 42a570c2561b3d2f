"""The paper's form: rotate the sensor image, crop the box the RGB camera sees (fractions), resize."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from omnivla.config_utils import plain
from omnivla.sensors.calibration.common import (
    INTERPOLATION,
    MIN_SUPPORT,
    Box,
    CalibrationError,
    box_is_full,
    check_box,
    check_interpolation,
    normalised_warp,
    number,
)

FIELDS = ("rotation_deg", "crop", "interpolation")

# cv2.warpAffine's fixed-point constants (imgwarp.cpp): AB_BITS fractional bits, INTER_BITS of them kept
_AB_BITS, _INTER_BITS = 10, 5
_INTER_TAB = 1 << _INTER_BITS


def _warp_affine_tables(
    m: np.ndarray, dst_hw: tuple[int, int], nearest: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """(CV_16SC2 coordinates, CV_16UC1 interpolation indices) as cv2.warpAffine computes them for an inverse
    map ``m``: per pixel, int(round(m0 * x * 1024)) + int(round((m1 * y + m2) * 1024)) + rounding offset,
    kept to 1/32 pixel (to 1 pixel for nearest)."""
    h, w = dst_hw
    scale = float(1 << _AB_BITS)
    x, y = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    half = (1 << _AB_BITS) // 2 if nearest else (1 << _AB_BITS) // _INTER_TAB // 2
    cx = np.rint(m[0, 0] * x * scale).astype(np.int64)
    cy = np.rint(m[1, 0] * x * scale).astype(np.int64)
    rx = np.rint((m[0, 1] * y + m[0, 2]) * scale).astype(np.int64) + half
    ry = np.rint((m[1, 1] * y + m[1, 2]) * scale).astype(np.int64) + half
    shift = _AB_BITS if nearest else _AB_BITS - _INTER_BITS
    big_x = (rx[:, None] + cx[None, :]) >> shift
    big_y = (ry[:, None] + cy[None, :]) >> shift
    if nearest:
        return np.stack([big_x, big_y], -1).clip(-32768, 32767).astype(np.int16), None
    xy = np.stack([big_x >> _INTER_BITS, big_y >> _INTER_BITS], -1).clip(-32768, 32767).astype(np.int16)
    alpha = ((big_y & (_INTER_TAB - 1)) * _INTER_TAB + (big_x & (_INTER_TAB - 1))).astype(np.uint16)
    return xy, alpha


#: least share of a resampled pixel's interpolation support that must lie on valid (finite) sensor pixels
@dataclass(frozen=True)
class RotateCropResize:
    """Maps a sensor image (rows, cols) into the RGB frame (H, W): rotate, crop a fractional box, resize."""

    rotation_deg: float = 0.0
    crop: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    interpolation: str = "linear"

    def __post_init__(self) -> None:
        _check_rotation(self.rotation_deg, "calibration")
        object.__setattr__(self, "crop", _check_crop(self.crop, "calibration"))
        check_interpolation(self.interpolation, "calibration")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "calibration") -> RotateCropResize:
        """Build from a mapping; errors name ``source`` (e.g. the file and sensor) and the offending field."""
        if not isinstance(data, Mapping):
            raise CalibrationError(
                f"{source}: expected a mapping with fields {FIELDS}, got {type(data).__name__}"
            )
        unknown = sorted(set(map(str, data)) - set(FIELDS))
        if unknown:
            raise CalibrationError(f"{source}: unknown field(s) {unknown}; allowed fields: {list(FIELDS)}")
        if "crop" not in data:
            raise CalibrationError(f"{source}: field 'crop' is missing (expected [x0, y0, x1, y1] fractions)")
        rotation = data.get("rotation_deg", 0.0)
        interpolation = data.get("interpolation", "linear")
        return cls(
            rotation_deg=_check_rotation(rotation, source),
            crop=_check_crop(data["crop"], source),
            interpolation=check_interpolation(interpolation, source),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "rotation_deg": self.rotation_deg,
            "crop": list(self.crop),
            "interpolation": self.interpolation,
        }

    def inverse_matrix(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        """2x3 affine taking an RGB pixel (u, v) to the sensor pixel (col, row) it samples (pixel centres)."""
        rows, cols = src_hw
        h, w = dst_hw
        x0, y0, x1, y1 = self.crop
        # dst pixel centre -> fraction inside the crop box -> pixel in the rotated sensor image.
        a = np.array(
            [
                [(x1 - x0) * cols / w, 0.0, (x0 + 0.5 * (x1 - x0) / w) * cols - 0.5],
                [0.0, (y1 - y0) * rows / h, (y0 + 0.5 * (y1 - y0) / h) * rows - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        # rotated -> source: inverse of cv2's counter-clockwise rotation about the image centre.
        rot = np.vstack(
            [cv2.getRotationMatrix2D(((cols - 1) / 2, (rows - 1) / 2), self.rotation_deg, 1.0), [0, 0, 1]]
        )
        return (np.linalg.inv(rot) @ a)[:2]

    def sensor_to_rgb(
        self, col: float, row: float, src_hw: tuple[int, int], dst_hw: tuple[int, int]
    ) -> tuple[float, float]:
        """Where sensor pixel (col, row) lands in the RGB frame, as (u, v) pixel coordinates."""
        m = np.vstack([self.inverse_matrix(src_hw, dst_hw), [0, 0, 1]])
        u, v, _ = np.linalg.solve(m, np.array([col, row, 1.0]))
        return float(u), float(v)

    def apply(self, values: np.ndarray, image_hw: tuple[int, int], box: Box | None = None) -> np.ndarray:
        """Sensor image (rows, cols) -> float32 (H, W) in the RGB frame, NaN outside the sensor's FOV.

        ``box`` (row and column slices of the RGB frame) computes that region only, bit for bit equal to
        ``apply(values, image_hw)[box]``: eq. 3 needs the sensor image inside the mask's bounding box only.
        """
        src = np.asarray(values, dtype=np.float32)
        if src.ndim != 2:
            raise ValueError(f"calibration input must be 2-D (rows, cols), got shape {src.shape}")
        h, w = (int(image_hw[0]), int(image_hw[1]))
        box = None if box is None else check_box(box, (h, w))
        interp = INTERPOLATION[self.interpolation]
        tables = None if box is None or box_is_full(box, (h, w)) else self._region_tables(src.shape, (h, w))
        if tables is not None:
            xy, alpha = tables[0][box], None if tables[1] is None else tables[1][box]

            def warp(image: np.ndarray) -> np.ndarray:
                return cv2.remap(image, xy, alpha, interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)

        else:
            m = self.inverse_matrix(src.shape, (h, w))
            kw = {
                "flags": interp | cv2.WARP_INVERSE_MAP,
                "borderMode": cv2.BORDER_CONSTANT,
                "borderValue": 0.0,
            }

            def warp(image: np.ndarray) -> np.ndarray:
                out = cv2.warpAffine(image, m, (w, h), **kw)
                return out if box is None else np.ascontiguousarray(out[box])

        if np.isfinite(src).all():  # the usual case (preprocess replaces NaN): one warp, cached support
            out = warp(src)
            support = self._inverse_support(src.shape, (h, w))
            return np.multiply(out, support if box is None else support[box], out=out)
        return normalised_warp(src, warp)

    @functools.lru_cache(maxsize=16)  # noqa: B019  (instances are frozen, hashable and few)
    def _region_tables(
        self, src_hw: tuple[int, int], dst_hw: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray | None] | None:
        """cv2.remap fixed-point tables reproducing cv2.warpAffine's per-pixel source coordinates; None when
        this OpenCV build's warpAffine gives other pixels (then a region is cut from the full warp).

        warpAffine rounds each pixel's source coordinate to 1/32 pixel from the absolute (x, y); a warp of
        the region with a shifted translation rounds differently (up to ~1 degC apart on noisy frames), but
        slices of these tables give exactly the full warp's pixels. Checked once per geometry on a probe.
        """
        h, w = dst_hw
        m = self.inverse_matrix(src_hw, dst_hw)
        nearest = self.interpolation == "nearest"
        xy, alpha = _warp_affine_tables(m, dst_hw, nearest)
        probe = np.random.default_rng(0).standard_normal(src_hw).astype(np.float32)
        interp = INTERPOLATION[self.interpolation]
        kw = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": 0.0}
        expected = cv2.warpAffine(probe, m, (w, h), flags=interp | cv2.WARP_INVERSE_MAP, **kw)
        if not np.array_equal(cv2.remap(probe, xy, alpha, interp, **kw), expected):
            return None
        xy.setflags(write=False)
        if alpha is not None:
            alpha.setflags(write=False)
        return xy, alpha

    @functools.lru_cache(maxsize=64)  # noqa: B019  (instances are frozen, hashable and few)
    def _inverse_support(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        """1 / (warped all-valid image) where it is >= 0.5, NaN elsewhere: the normaliser of :meth:`apply`
        for a fully finite source, which depends on the geometry only."""
        h, w = dst_hw
        m = self.inverse_matrix(src_hw, dst_hw)
        flags = INTERPOLATION[self.interpolation] | cv2.WARP_INVERSE_MAP
        den = cv2.warpAffine(
            np.ones(src_hw, np.float32), m, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT
        )
        inv = np.full((h, w), np.nan, dtype=np.float32)
        ok = den >= MIN_SUPPORT
        inv[ok] = 1.0 / den[ok]
        inv.setflags(write=False)
        return inv


def _check_rotation(value: Any, source: str) -> float:
    return number(value, "rotation_deg", source)


def _check_crop(value: Any, source: str) -> tuple[float, float, float, float]:
    value = plain(value)
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise CalibrationError(f"{source}: field 'crop' must be [x0, y0, x1, y1] (fractions), got {value!r}")
    x0, y0, x1, y1 = (number(v, "crop", source) for v in value)
    if not (x1 > x0 and y1 > y0):
        raise CalibrationError(f"{source}: field 'crop' needs x1 > x0 and y1 > y0, got {[x0, y0, x1, y1]}")
    return (x0, y0, x1, y1)

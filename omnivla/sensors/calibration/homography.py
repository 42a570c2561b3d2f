"""A fitted homography: sensor (col, row) -> RGB (u, v), resampled once with cv2.warpPerspective; NaN
outside the sensor's field of view. ``python -m omnivla.calibrate`` fits it from point pairs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from omnivla.sensors.calibration.common import (
    INTERPOLATION,
    Box,
    CalibrationError,
    check_box,
    check_interpolation,
    hw_field,
    matrix_field,
    normalised_warp,
    pixel_scale,
)


@dataclass(frozen=True)
class Homography:
    """Sensor image (col, row) -> RGB pixel (u, v) by a 3x3 homography fitted at (sensor_hw, image_hw)."""

    matrix: np.ndarray
    sensor_hw: tuple[int, int]
    image_hw: tuple[int, int]
    interpolation: str = "linear"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "calibration") -> Homography:
        allowed = {"homography", "sensor_hw", "image_hw", "interpolation"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise CalibrationError(f"{source}: unknown field(s) {unknown}; allowed fields: {sorted(allowed)}")
        for f in ("sensor_hw", "image_hw"):
            if f not in data:
                raise CalibrationError(f"{source}: field '{f}' is missing (expected [rows, cols])")
        m = matrix_field(data["homography"], (3, 3), "homography", source)
        if abs(np.linalg.det(m)) < 1e-12:
            raise CalibrationError(f"{source}: field 'homography' is singular")
        interp = check_interpolation(data.get("interpolation", "linear"), source)
        return cls(
            m,
            hw_field(data["sensor_hw"], "sensor_hw", source),
            hw_field(data["image_hw"], "image_hw", source),
            interp,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "homography": [[float(v) for v in row] for row in self.matrix],
            "sensor_hw": list(self.sensor_hw),
            "image_hw": list(self.image_hw),
            "interpolation": self.interpolation,
        }

    def matrix_for(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        return pixel_scale(self.image_hw, dst_hw) @ self.matrix @ pixel_scale(src_hw, self.sensor_hw)

    def apply(self, values: np.ndarray, image_hw: tuple[int, int], box: Box | None = None) -> np.ndarray:
        """Sensor image -> float32 (H, W), NaN outside the FOV; ``box``: that region of it.

        A region is cut from the full warp: warpPerspective's fixed-point coordinates depend on its block
        layout, so a warp of the region alone would not give the same pixels.
        """
        src = np.asarray(values, dtype=np.float32)
        if src.ndim != 2:
            raise ValueError(f"calibration input must be 2-D (rows, cols), got shape {src.shape}")
        h, w = int(image_hw[0]), int(image_hw[1])
        if box is not None:
            return np.ascontiguousarray(self.apply(src, (h, w))[check_box(box, (h, w))])
        m = self.matrix_for(src.shape, (h, w))
        kw = {
            "flags": INTERPOLATION[self.interpolation],
            "borderMode": cv2.BORDER_CONSTANT,
            "borderValue": 0.0,
        }
        return normalised_warp(src, lambda image: cv2.warpPerspective(image, m, (w, h), **kw))


def fit_homography(sensor_pts: np.ndarray, rgb_pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares homography (cv2.findHomography, all points) and each pair's reprojection error (px)."""
    src = np.asarray(sensor_pts, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(rgb_pts, dtype=np.float64).reshape(-1, 2)
    if len(src) != len(dst) or len(src) < 4:
        raise CalibrationError(
            f"pairs: need >= 4 point pairs (sensor, rgb) of equal count, got {len(src)}, {len(dst)}"
        )
    m, _ = cv2.findHomography(src, dst, 0)
    if m is None:
        raise CalibrationError("pairs: the points are degenerate (collinear?); no homography fits")
    m = m / m[2, 2]
    proj = cv2.perspectiveTransform(src[None], m)[0]
    return m, np.linalg.norm(proj - dst, axis=1)

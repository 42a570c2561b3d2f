"""Calibrations beyond rotate + crop: a fitted homography, and the physical projection of angular maps.

Both resample once with precomputed tables (cv2.warpPerspective / cv2.remap) and give NaN outside the
sensor's field of view. Formats: see omnivla.sensors.calibration.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from omnivla.sensors.calibration import (
    _INTERPOLATION,
    Box,
    CalibrationError,
    _check_interpolation,
    check_box,
    normalised_warp,
)


def _matrix(value: Any, shape: tuple[int, ...], name: str, where: str) -> np.ndarray:
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"{where}: field '{name}' must be a {shape} array of numbers, got {value!r}"
        ) from None
    if m.shape != shape or not np.isfinite(m).all():
        raise CalibrationError(f"{where}: field '{name}' must be a finite {shape} array, got shape {m.shape}")
    return m


def _hw(value: Any, name: str, where: str) -> tuple[int, int]:
    hw = _matrix(value, (2,), name, where)
    if np.any(hw < 1) or np.any(hw != np.round(hw)):
        raise CalibrationError(
            f"{where}: field '{name}' must be [rows, cols] positive integers, got {value!r}"
        )
    return int(hw[0]), int(hw[1])


def _pixel_scale(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """3x3 taking pixel coordinates (centres at integers) at size src_hw to the same points at dst_hw."""
    sx, sy = dst_hw[1] / src_hw[1], dst_hw[0] / src_hw[0]
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])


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
        m = _matrix(data["homography"], (3, 3), "homography", source)
        if abs(np.linalg.det(m)) < 1e-12:
            raise CalibrationError(f"{source}: field 'homography' is singular")
        interp = _check_interpolation(data.get("interpolation", "linear"), source)
        return cls(
            m, _hw(data["sensor_hw"], "sensor_hw", source), _hw(data["image_hw"], "image_hw", source), interp
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "homography": [[float(v) for v in row] for row in self.matrix],
            "sensor_hw": list(self.sensor_hw),
            "image_hw": list(self.image_hw),
            "interpolation": self.interpolation,
        }

    def matrix_for(self, src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
        return _pixel_scale(self.image_hw, dst_hw) @ self.matrix @ _pixel_scale(src_hw, self.sensor_hw)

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
            "flags": _INTERPOLATION[self.interpolation],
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


@dataclass(frozen=True)
class AngularProjection:
    """Each RGB pixel's ray hits the table plane; that point's (az, el) samples the map."""

    camera_matrix: np.ndarray
    image_hw: tuple[int, int]
    rotation: np.ndarray
    translation: np.ndarray
    plane: np.ndarray
    interpolation: str = "linear"
    _tables: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "calibration") -> AngularProjection:
        p = data.get("projection")
        if not isinstance(p, Mapping):
            raise CalibrationError(f"{source}: field 'projection' must be a mapping, got {type(p).__name__}")
        need = ("camera_matrix", "image_hw", "rotation", "translation", "plane")
        missing = [f for f in need if f not in p]
        if missing:
            raise CalibrationError(f"{source}: field(s) {['projection.' + f for f in missing]} missing")
        rot = _matrix(p["rotation"], (3, 3), "projection.rotation", source)
        # orthonormal; det -1 is allowed: DESIGN.md's sensor frame (x right, y up, z forward) is
        # left-handed, OpenCV's camera frame (x right, y down, z forward) right-handed
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-5):
            raise CalibrationError(f"{source}: field 'projection.rotation' must be orthonormal (R R^T = I)")
        plane = _matrix(p["plane"], (4,), "projection.plane", source)
        if np.linalg.norm(plane[:3]) == 0:
            raise CalibrationError(
                f"{source}: field 'projection.plane' needs a non-zero normal [nx, ny, nz, d]"
            )
        return cls(
            _matrix(p["camera_matrix"], (3, 3), "projection.camera_matrix", source),
            _hw(p["image_hw"], "projection.image_hw", source),
            rot,
            _matrix(p["translation"], (3,), "projection.translation", source),
            plane,
            _check_interpolation(data.get("interpolation", "linear"), source),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "projection": {
                "camera_matrix": self.camera_matrix.tolist(),
                "image_hw": list(self.image_hw),
                "rotation": self.rotation.tolist(),
                "translation": self.translation.tolist(),
                "plane": self.plane.tolist(),
            },
            "interpolation": self.interpolation,
        }

    def directions(self, image_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(az, el) in degrees of every RGB pixel's plane point, (H, W) each; NaN where the ray misses."""
        h, w = image_hw
        k = _pixel_scale(self.image_hw, (h, w)) @ self.camera_matrix
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(k).T  # (H, W, 3) camera frame
        n, d = self.plane[:3], self.plane[3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = d / (rays @ n)
        t = np.where(t > 0, t, np.nan)
        pts = (rays * t[..., None]) @ self.rotation.T + self.translation  # sensor frame
        az = np.degrees(np.arctan2(pts[..., 0], pts[..., 2]))
        el = np.degrees(np.arctan2(pts[..., 1], np.hypot(pts[..., 0], pts[..., 2])))
        behind = ~(pts[..., 2] > 0)
        return np.where(behind, np.nan, az), np.where(behind, np.nan, el)

    def tables(self, az_deg: np.ndarray, el_deg: np.ndarray, image_hw: tuple[int, int]):
        """cv2.remap tables (map_x = column, map_y = row of the SensorMap), cached per grid and size."""
        key = (tuple(np.round(az_deg, 9)), tuple(np.round(el_deg, 9)), tuple(image_hw))
        if key not in self._tables:
            az, el = self.directions(image_hw)
            col = (
                (az - az_deg[0]) / (az_deg[-1] - az_deg[0]) * (len(az_deg) - 1) if len(az_deg) > 1 else az * 0
            )
            row = (
                (el - el_deg[0]) / (el_deg[-1] - el_deg[0]) * (len(el_deg) - 1) if len(el_deg) > 1 else el * 0
            )
            out = ~((col >= -0.5) & (col <= len(az_deg) - 0.5) & (row >= -0.5) & (row <= len(el_deg) - 0.5))
            self._tables[key] = (
                np.nan_to_num(col, nan=-10).astype(np.float32),
                np.nan_to_num(row, nan=-10).astype(np.float32),
                out,
            )
        return self._tables[key]

    def apply_map(self, sensor_map: Any, image_hw: tuple[int, int], box: Box | None = None) -> np.ndarray:
        """Angular map -> float32 (H, W), NaN outside the FOV; ``box``: that region only (remap is per pixel,
        so slices of the tables give exactly the full result's pixels)."""
        if sensor_map.kind != "angular":
            raise CalibrationError("projection calibration needs an angular SensorMap (radar, microphones)")
        mx, my, out = self.tables(sensor_map.azimuth_deg, sensor_map.elevation_deg, image_hw)
        if box is not None:
            box = check_box(box, (int(image_hw[0]), int(image_hw[1])))
            mx, my, out = mx[box], my[box], out[box]
        src = np.asarray(sensor_map.values, dtype=np.float32)
        res = cv2.remap(src, mx, my, _INTERPOLATION[self.interpolation], borderMode=cv2.BORDER_REPLICATE)
        res[out] = np.nan
        return res

"""The physical projection of an angular map (radar, microphone array): each RGB pixel's ray through the
working plane -> the sensor's (azimuth, elevation), resampled once with cv2.remap; NaN outside its field of
view."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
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
    pixel_scale,
)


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
        rot = matrix_field(p["rotation"], (3, 3), "projection.rotation", source)
        # orthonormal; det -1 is allowed: the sensor frame of omnivla.sensors.scene (x right, y up,
        # z forward) is left-handed, OpenCV's camera frame (x right, y down, z forward) right-handed
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-5):
            raise CalibrationError(f"{source}: field 'projection.rotation' must be orthonormal (R R^T = I)")
        plane = matrix_field(p["plane"], (4,), "projection.plane", source)
        if np.linalg.norm(plane[:3]) == 0:
            raise CalibrationError(
                f"{source}: field 'projection.plane' needs a non-zero normal [nx, ny, nz, d]"
            )
        return cls(
            matrix_field(p["camera_matrix"], (3, 3), "projection.camera_matrix", source),
            hw_field(p["image_hw"], "projection.image_hw", source),
            rot,
            matrix_field(p["translation"], (3,), "projection.translation", source),
            plane,
            check_interpolation(data.get("interpolation", "linear"), source),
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
        k = pixel_scale(self.image_hw, (h, w)) @ self.camera_matrix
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
        res = cv2.remap(src, mx, my, INTERPOLATION[self.interpolation], borderMode=cv2.BORDER_REPLICATE)
        res[out] = np.nan
        return res

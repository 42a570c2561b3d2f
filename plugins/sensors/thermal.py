"""Radiometric thermal camera (MLX90640-like 24x32 by default): a °C raster, calibrated into the RGB frame."""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap, SensorPlugin
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import FixedColormap
from omnivla.sim.scene import Scene, pinhole_table_points

#: calibration of the synthetic rig (omnivla.sim.scene.pinhole_calibration of the default mount)
DEFAULT_CALIBRATION = {"rotation_deg": 10.0, "crop": [0.0774, -0.0464, 0.8458, 0.9781]}


@SENSORS.register("thermal")
class ThermalCamera(SensorPlugin):
    """Thermal raster in °C. The mount, FOV, noise and blur parameters feed only ``simulate``."""

    unit = "degC"

    def __init__(
        self,
        rows: int = 24,
        cols: int = 32,
        fov_deg: float = 55.0,
        mount_xyz: Sequence[float] = (0.03, -0.02, 0.75),
        mount_yaw_deg: float = 10.0,
        ambient_c: float = 24.0,
        noise_c: float = 0.08,
        blur_sigma_px: float = 0.6,
        vmin: float = 15.0,
        vmax: float = 45.0,
        colormap: str = "inferno",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
    ) -> None:
        if rows < 1 or cols < 1:
            raise ValueError(f"rows and cols must be >= 1, got rows={rows}, cols={cols}")
        self.rows, self.cols = int(rows), int(cols)
        self.fov_deg = float(fov_deg)
        self.mount_xyz = tuple(float(v) for v in mount_xyz)
        self.mount_yaw_deg = float(mount_yaw_deg)
        self.ambient_c = float(ambient_c)
        self.noise_c = float(noise_c)
        self.blur_sigma_px = float(blur_sigma_px)
        self.cmap = FixedColormap(float(vmin), float(vmax), colormap, tuple(nan_color))
        self.calibration = load_calibration(calibration, "thermal")
        self._sim_points: tuple[np.ndarray, np.ndarray] | None = None

    def raw_spec(self) -> RawSpec:
        return RawSpec((self.rows, self.cols))

    def preprocess(self, raw: np.ndarray) -> SensorMap:
        """NaN/Inf pixels (dead pixels, dropped packets) become the frame's finite median, flag "nonfinite".

        The median keeps the replaced pixels neutral (neither hot nor cold spots); a frame with no finite
        pixel at all becomes uniform ``ambient_c`` with flags "nonfinite" and "all_nonfinite".
        """
        arr = np.asarray(raw, dtype=np.float32)
        if arr.ndim != 2:
            raise ValueError(f"raw: thermal frame must be 2-D (rows, cols) in degC, got shape {arr.shape}")
        finite = np.isfinite(arr)
        if finite.all():
            return SensorMap(arr.copy(), "degC", "pixel")
        if not finite.any():
            values = np.full(arr.shape, self.ambient_c, dtype=np.float32)
            return SensorMap(values, "degC", "pixel", flags=frozenset({"nonfinite", "all_nonfinite"}))
        values = np.where(finite, arr, np.median(arr[finite])).astype(np.float32)
        return SensorMap(values, "degC", "pixel", flags=frozenset({"nonfinite"}))

    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
        return self.calibration.apply(sensor_map.values, image_hw)

    def colormap(self, aligned: np.ndarray) -> np.ndarray:
        return self.cmap(aligned)

    def simulate(self, scene: Scene) -> np.ndarray:
        """Object temperatures seen from the camera's own mount; ambient elsewhere; blur + noise.

        Footprints are projected on the table plane (no parallax), rendered 2x2 supersampled so edges
        mix like a real pixel's integration, then blurred (optics) and given seeded sensor noise.
        """
        if self._sim_points is None:
            self._sim_points = pinhole_table_points(
                self.mount_xyz, self.mount_yaw_deg, self.rows, self.cols, self.fov_deg, 0.0, supersample=2
            )
        wx, wy = self._sim_points
        temp = np.full(wx.shape, scene.ambient_c, dtype=np.float32)
        for obj in scene.by_height():
            t = scene.ambient_c if obj.temperature_c is None else obj.temperature_c
            temp[obj.contains(wx, wy)] = t
        img = temp.reshape(self.rows, 2, self.cols, 2).mean(axis=(1, 3))
        if self.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_sigma_px, borderType=cv2.BORDER_REPLICATE)
        rng = np.random.default_rng([scene.noise_seed, zlib.crc32(b"thermal")])
        img = img + rng.normal(0.0, self.noise_c, img.shape).astype(np.float32)
        return img.astype(np.float32)

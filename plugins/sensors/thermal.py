"""Radiometric thermal camera (MLX90640-like 24x32 by default): a °C raster, calibrated into the RGB frame.

``camera: lepton35 | mlx90640 | <path.yaml>`` (omnivla/sensors/boards/) sets resolution, FOV, NETD, blur and
the native input format; :meth:`ThermalCamera.convert` turns a native frame (Lepton centikelvin, MLX90640
°C values) into the °C raster that ``preprocess`` and the datasets use.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap
from omnivla.sensors.boards import layered, load_board
from omnivla.sensors.calibrated import CalibratedSensor
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import FixedColormap
from omnivla.sensors.scene import TEMPERATURE_RENDER, PinholeCamera, Scene, pinhole_table_points
from omnivla.sensors.thermal_formats import CONVERTERS, celsius_to_lepton35, to_celsius
from omnivla.sensors.thermal_model import render

#: calibration of the synthetic rig (omnivla.sim.scene.pinhole_calibration of the default mount)
DEFAULT_CALIBRATION = {"rotation_deg": 10.0, "crop": [0.0774, -0.0464, 0.8458, 0.9781]}


#: the synthetic rig's camera (MLX90640-like); a ``camera`` board file, then explicit arguments, override it
_CAMERA = {
    "rows": 24,
    "cols": 32,
    "fov_deg": 55.0,
    "noise_c": 0.08,
    "blur_sigma_px": 0.6,
    "input_format": "degC",
    "telemetry_rows": 0,
}


@SENSORS.register("thermal")
class ThermalCamera(CalibratedSensor):
    """Thermal raster in °C. The mount, FOV, noise and blur parameters feed only ``simulate``."""

    unit = "degC"
    renders = frozenset({TEMPERATURE_RENDER})

    def __init__(
        self,
        camera: str | Path | None = None,
        input_format: str | None = None,
        telemetry_rows: int | None = None,
        rows: int | None = None,
        cols: int | None = None,
        fov_deg: float | None = None,
        mount_xyz: Sequence[float] = (0.03, -0.02, 0.75),
        mount_yaw_deg: float = 10.0,
        ambient_c: float = 24.0,
        noise_c: float | None = None,
        blur_sigma_px: float | None = None,
        vmin: float = 15.0,
        vmax: float = 45.0,
        colormap: str = "inferno",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
    ) -> None:
        board = load_board(camera, "thermal") if camera is not None else {}
        if "netd_c" in board:  # a datasheet's NETD is the simulated per-pixel noise
            board = {**board, "noise_c": board["netd_c"]}
        self.camera = None if camera is None else str(camera)
        given = {"rows": rows, "cols": cols, "fov_deg": fov_deg, "noise_c": noise_c}
        given |= {
            "blur_sigma_px": blur_sigma_px,
            "input_format": input_format,
            "telemetry_rows": telemetry_rows,
        }
        p = layered(given, board, _CAMERA)
        rows, cols, fov_deg = int(p["rows"]), int(p["cols"]), float(p["fov_deg"])
        noise_c, blur_sigma_px = float(p["noise_c"]), float(p["blur_sigma_px"])
        self.input_format = str(p["input_format"])
        self.telemetry_rows = int(p["telemetry_rows"])
        if self.input_format not in CONVERTERS:
            raise ValueError(f"input_format: expected one of {sorted(CONVERTERS)}, got {self.input_format!r}")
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

    def convert(self, native: np.ndarray) -> np.ndarray:
        """The camera's native frame (``input_format``) -> float32 (rows, cols) °C raster."""
        kw = {"telemetry_rows": self.telemetry_rows} if self.input_format == "lepton35_centikelvin" else {}
        return to_celsius(native, self.input_format, **kw)

    def to_storage(self, raw: np.ndarray) -> np.ndarray:
        """Datasets store a °C raster, whatever the camera's native format."""
        return self.convert(raw)

    def pinhole(self) -> PinholeCamera:
        """The camera a simulator renders temperatures through (:data:`TEMPERATURE_RENDER`)."""
        return PinholeCamera(self.mount_xyz, self.mount_yaw_deg, self.fov_deg, self.rows, self.cols)

    def native_from_celsius(self, celsius: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`convert` for the forward model (Lepton: centikelvin with zeroed telemetry)."""
        if self.input_format != "lepton35_centikelvin":
            return celsius
        native = celsius_to_lepton35(celsius)
        return np.vstack([native, np.zeros((self.telemetry_rows, native.shape[1]), native.dtype)])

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
        objs = scene.by_height()
        rng = np.random.default_rng([scene.noise_seed, zlib.crc32(b"thermal")])
        celsius = render(
            (self.rows, self.cols),
            [o.contains(wx, wy) for o in objs],
            [scene.ambient_c if o.temperature_c is None else o.temperature_c for o in objs],
            [getattr(o, "emissivity", 1.0) for o in objs],
            scene.ambient_c,
            supersample=2,
            blur_sigma_px=self.blur_sigma_px,
            netd_c=self.noise_c,
            rng=rng,
        )
        return self.native_from_celsius(celsius)  # what the camera's driver would give

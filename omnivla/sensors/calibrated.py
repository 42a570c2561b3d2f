"""``CalibratedSensor``: a sensor whose image is its calibration followed by its colormap, pixel by pixel.

Most sensors are exactly that (the three built-in ones are), and then the image inside a box can be computed
alone: the sensor-masked image needs the sensor only inside the mask's bounding box
(``omnivla.perception.roi``). A subclass sets ``self.calibration`` (``omnivla.sensors.calibration``) and
``self.cmap`` (``omnivla.sensors.colormaps``) and gets ``calibrate``, ``colormap`` and ``image_region``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from omnivla.config_utils import plain
from omnivla.sensors.base import SensorMap, SensorPlugin
from omnivla.sensors.calibration import Box, CalibrationError, apply_calibration


def default_calibration_problem(
    sensor: str,
    calibration: Any,
    default: Mapping[str, Any],
    extent: Sequence[float],
    default_extent: Sequence[float],
) -> str | None:
    """Why ``calibration`` cannot be used, or None: the plugin's default calibration was fitted for the
    default grid's angular extent (azimuth min/max, elevation min/max), so it is wrong for another one."""
    if not isinstance(calibration, Mapping) or plain(calibration) != plain(default):
        return None  # the user's own calibration
    if np.allclose(np.asarray(extent, float), np.asarray(default_extent, float)):
        return None
    az0, az1, el0, el1 = (float(v) for v in extent)
    d_az0, d_az1, d_el0, d_el1 = (float(v) for v in default_extent)
    return (
        f"sensor '{sensor}': its calibration is the synthetic rig's default, fitted for the grid azimuth "
        f"[{d_az0:g}, {d_az1:g}] deg, elevation [{d_el0:g}, {d_el1:g}] deg; this sensor's grid is azimuth "
        f"[{az0:g}, {az1:g}], elevation [{el0:g}, {el1:g}] (board or grid arguments): fit a calibration "
        f"for it and set sensor.{sensor}.calibration (docs/ARCHITECTURE.md, 'Calibration')"
    )


class CalibratedSensor(SensorPlugin):
    calibration: object
    cmap: object
    #: why the calibration cannot be used (a default fitted for another grid), or None
    calibration_problem: str | None = None

    def check_calibration(self) -> None:
        """Raise :class:`CalibrationError` if the calibration does not fit this sensor."""
        if self.calibration_problem:
            raise CalibrationError(self.calibration_problem)

    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
        self.check_calibration()
        return apply_calibration(self.calibration, sensor_map, image_hw)

    def colormap(self, aligned: np.ndarray) -> np.ndarray:
        return self.cmap(aligned)

    def region_is_exact(self) -> bool:
        """Whether a box alone gives the full image's pixels there: not with a colormap that depends on the
        whole frame (``reference_db: peak``), nor for a subclass replacing ``calibrate`` or ``colormap``."""
        cls = type(self)
        own = cls.calibrate is CalibratedSensor.calibrate and cls.colormap is CalibratedSensor.colormap
        return own and bool(getattr(self.cmap, "pixelwise", False))

    def image_region(self, sensor_map: SensorMap, image_hw: tuple[int, int], box: Box) -> np.ndarray | None:
        """``colormap(calibrate(map, hw))[box]`` computed for the box alone; None where not exact."""
        if not self.region_is_exact():
            return None
        self.check_calibration()
        return self.cmap(apply_calibration(self.calibration, sensor_map, image_hw, box))

    def colour_region(self, aligned: np.ndarray, box: Box) -> np.ndarray | None:
        """``colormap(aligned)[box]`` from an already calibrated full map; None where not exact."""
        return self.cmap(aligned[box]) if self.region_is_exact() else None

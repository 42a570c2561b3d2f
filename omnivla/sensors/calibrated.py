"""``CalibratedSensor``: a sensor whose image is its calibration followed by its colormap, pixel by pixel.

Most sensors are exactly that (the three built-in ones are), and then the image inside a box can be computed
alone: the sensor-masked image needs the sensor only inside the mask's bounding box
(``omnivla.perception.roi``). A subclass sets ``self.calibration`` (``omnivla.sensors.calibration``) and
``self.cmap`` (``omnivla.sensors.colormaps``) and gets ``calibrate``, ``colormap`` and ``image_region``.
"""

from __future__ import annotations

import numpy as np

from omnivla.sensors.base import SensorMap, SensorPlugin
from omnivla.sensors.calibration import Box, apply_calibration


class CalibratedSensor(SensorPlugin):
    calibration: object
    cmap: object

    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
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
        return self.cmap(apply_calibration(self.calibration, sensor_map, image_hw, box))

    def colour_region(self, aligned: np.ndarray, box: Box) -> np.ndarray | None:
        """``colormap(aligned)[box]`` from an already calibrated full map; None where not exact."""
        return self.cmap(aligned[box]) if self.region_is_exact() else None

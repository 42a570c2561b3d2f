"""The MLX90640 driver against a replay sensor with Adafruit's getFrame(list) interface."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.drivers.mlx90640 import MLX90640Camera, MLX90640Error
from omnivla.registry import SENSORS


class ReplaySensor:
    def __init__(self, frames) -> None:
        self.frames = list(frames)

    def getFrame(self, buffer):  # noqa: N802  (Adafruit's name)
        if not self.frames:
            raise OSError("I2C read timed out")
        buffer[:] = list(self.frames.pop(0).ravel())


def test_a_replayed_frame_gives_the_plugins_sensor_map():
    camera = SENSORS.build("thermal", input_format="mlx90640")
    celsius = np.linspace(20.0, 35.0, 768, dtype=np.float32).reshape(24, 32)
    driver = MLX90640Camera(refresh_hz=16, sensor=lambda hz: ReplaySensor([celsius]))
    frame = driver.read()
    np.testing.assert_array_equal(frame.celsius, celsius)
    np.testing.assert_array_equal(camera.preprocess(frame.celsius).values, camera.preprocess(celsius).values)
    with pytest.raises(MLX90640Error, match="frame read failed"):
        driver.read()


def test_a_bad_rate_or_a_bad_read_is_named():
    with pytest.raises(MLX90640Error, match="refresh_hz"):
        MLX90640Camera(refresh_hz=10, sensor=lambda hz: ReplaySensor([]))
    bad = np.full((24, 32), np.nan, np.float32)
    with pytest.raises(MLX90640Error, match="non-finite"):
        MLX90640Camera(sensor=lambda hz: ReplaySensor([bad])).read()

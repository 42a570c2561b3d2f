"""Melexis MLX90640 over I2C with Adafruit's driver (adafruit-circuitpython-mlx90640): 768 temperatures in
°C per frame, the ``thermal`` plugin's ``mlx90640`` format, at a configurable refresh rate.

The sensor delivers a frame as two interleaved subpages; ``getFrame`` waits for both. Refresh rates are the
chip's: 0.5, 1, 2, 4, 8, 16, 32 or 64 Hz (the I2C bus must run at 800 kHz or more above 4 Hz).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

REFRESH_HZ = (0.5, 1, 2, 4, 8, 16, 32, 64)
_RATE_NAMES = {0.5: "REFRESH_0_5_HZ", 1: "REFRESH_1_HZ", 2: "REFRESH_2_HZ", 4: "REFRESH_4_HZ"}
_RATE_NAMES |= {8: "REFRESH_8_HZ", 16: "REFRESH_16_HZ", 32: "REFRESH_32_HZ", 64: "REFRESH_64_HZ"}


class MLX90640Error(RuntimeError):
    """The sensor is absent, or a frame could not be read."""


@dataclass(frozen=True)
class MLX90640Frame:
    celsius: np.ndarray  # float32 (24, 32)
    timestamp: float


def _adafruit_sensor(refresh_hz: float):
    try:
        import adafruit_mlx90640
        import board
        import busio
    except ImportError as exc:
        raise MLX90640Error(
            "the MLX90640 needs adafruit-circuitpython-mlx90640 (and Blinka on the host): "
            "pip install adafruit-circuitpython-mlx90640"
        ) from exc
    try:
        sensor = adafruit_mlx90640.MLX90640(busio.I2C(board.SCL, board.SDA, frequency=800_000))
    except (OSError, ValueError) as exc:
        raise MLX90640Error(f"no MLX90640 on the I2C bus (address 0x33): {exc}") from exc
    sensor.refresh_rate = getattr(adafruit_mlx90640.RefreshRate, _RATE_NAMES[refresh_hz])
    return sensor


class MLX90640Camera:
    """``read()`` returns the next :class:`MLX90640Frame`; ``sensor`` makes the Adafruit-like sensor object
    (tests pass a replay one)."""

    def __init__(self, refresh_hz: float = 8, sensor: Callable[[float], object] = _adafruit_sensor) -> None:
        if refresh_hz not in REFRESH_HZ:
            raise MLX90640Error(f"refresh_hz: the MLX90640 runs at {REFRESH_HZ} Hz, got {refresh_hz}")
        self.refresh_hz = refresh_hz
        self._sensor = sensor(refresh_hz)
        self._buffer = [0.0] * 768

    def read(self) -> MLX90640Frame:
        try:
            self._sensor.getFrame(self._buffer)
        except (OSError, ValueError, RuntimeError) as exc:  # I2C errors, a subpage mismatch
            raise MLX90640Error(f"MLX90640 frame read failed ({exc}); is the I2C bus at 800 kHz?") from exc
        celsius = np.asarray(self._buffer, dtype=np.float32).reshape(24, 32)
        if not np.isfinite(celsius).all():
            raise MLX90640Error("MLX90640 returned non-finite temperatures (a bad read); read again")
        return MLX90640Frame(celsius.copy(), time.monotonic())

"""Named converters from real thermal cameras' native frames to the °C raster datasets store.

- ``lepton35_centikelvin``: FLIR Lepton 3.5 radiometric (TLinear on) over PureThermal (UVC Y16), uint16
  centikelvin, 160 x 120 (+ telemetry rows when enabled): °C = v / 100 - 273.15, telemetry rows stripped.
- ``mlx90640``: Melexis MLX90640 frames from the vendor driver, already °C, 768 values row-major or (24, 32).
- ``degC``: a °C raster as is.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

KELVIN_OFFSET = 273.15


def lepton35_centikelvin(frame: np.ndarray, telemetry_rows: int = 0, telemetry_at: str = "end") -> np.ndarray:
    """uint16 centikelvin (120 + telemetry_rows, 160) -> float32 (120, 160) °C."""
    v = np.asarray(frame)
    if v.ndim != 2 or v.shape != (120 + telemetry_rows, 160):
        raise ValueError(
            f"lepton35_centikelvin: frame must be (120 + telemetry_rows, 160) = "
            f"({120 + telemetry_rows}, 160), got {v.shape}"
        )
    if telemetry_at not in ("start", "end"):
        raise ValueError(f"telemetry_at: expected 'start' or 'end', got {telemetry_at!r}")
    if telemetry_rows:
        v = v[telemetry_rows:] if telemetry_at == "start" else v[:120]
    return (v.astype(np.float64) / 100.0 - KELVIN_OFFSET).astype(np.float32)


def celsius_to_lepton35(celsius: np.ndarray) -> np.ndarray:
    """Inverse of :func:`lepton35_centikelvin` (no telemetry): uint16 centikelvin."""
    return np.round((np.asarray(celsius, np.float64) + KELVIN_OFFSET) * 100.0).astype(np.uint16)


def mlx90640(frame: np.ndarray) -> np.ndarray:
    """768 °C values (row-major) or (24, 32) -> float32 (24, 32) °C."""
    v = np.asarray(frame, dtype=np.float32)
    if v.size != 768 or v.ndim not in (1, 2) or (v.ndim == 2 and v.shape != (24, 32)):
        raise ValueError(f"mlx90640: frame must be 768 values or (24, 32) °C, got shape {v.shape}")
    return v.reshape(24, 32).copy()


def degc(frame: np.ndarray) -> np.ndarray:
    return np.asarray(frame, dtype=np.float32)


CONVERTERS: dict[str, Callable[..., np.ndarray]] = {
    "lepton35_centikelvin": lepton35_centikelvin,
    "mlx90640": mlx90640,
    "degC": degc,
}


def to_celsius(frame: np.ndarray, input_format: str, **kwargs) -> np.ndarray:
    if input_format not in CONVERTERS:
        raise ValueError(f"input_format: expected one of {sorted(CONVERTERS)}, got {input_format!r}")
    return CONVERTERS[input_format](frame, **kwargs)

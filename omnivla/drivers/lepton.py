"""FLIR Lepton 3.5 on a PureThermal board over UVC: raw radiometric Y16 frames (TLinear on: uint16
centikelvin) through OpenCV's V4L2 backend, in the ``thermal`` plugin's ``lepton35_centikelvin`` format.

OpenCV is asked for FOURCC ``Y16 `` with ``CAP_PROP_CONVERT_RGB=0``, so it hands over the 16-bit values
instead of a colour-converted picture; some backends return the raw buffer as bytes, which is read back as
little-endian uint16. With telemetry enabled the PureThermal firmware streams 160 x 122 (two telemetry rows,
at the end by default); the plugin's ``telemetry_rows`` strips them. The Lepton runs at about 8.7 Hz.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

WIDTH, HEIGHT = 160, 120


class ThermalCameraError(RuntimeError):
    """The camera is absent, unplugged, or delivers frames that are not Lepton Y16."""


@dataclass(frozen=True)
class ThermalFrame:
    centikelvin: np.ndarray  # uint16 (120 + telemetry_rows, 160)
    timestamp: float  # time.monotonic() when read


def _opencv_capture(device: int | str):
    import cv2

    return cv2.VideoCapture(device, cv2.CAP_V4L2)


class LeptonCamera:
    """``read()`` returns the next :class:`ThermalFrame`; ``capture`` makes the OpenCV-like capture (tests
    pass a replay device)."""

    def __init__(
        self,
        device: int | str = 0,
        telemetry_rows: int = 0,
        capture: Callable[[int | str], object] = _opencv_capture,
    ) -> None:
        import cv2

        self.device, self.telemetry_rows = device, int(telemetry_rows)
        self.shape = (HEIGHT + self.telemetry_rows, WIDTH)
        self._capture = capture(device)
        if not self._capture.isOpened():
            raise ThermalCameraError(
                f"no thermal camera at {device!r} (is the PureThermal board plugged in? `v4l2-ctl "
                "--list-devices` lists it; set the device index or /dev/videoN path)"
            )
        self._capture.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"Y16 "))
        self._capture.set(cv2.CAP_PROP_CONVERT_RGB, 0)

    def read(self) -> ThermalFrame:
        ok, frame = self._capture.read()
        if not ok or frame is None:
            raise ThermalCameraError(f"thermal camera {self.device!r} returned no frame (unplugged?)")
        return ThermalFrame(self._as_y16(np.asarray(frame)), time.monotonic())

    def _as_y16(self, frame: np.ndarray) -> np.ndarray:
        if frame.dtype == np.uint8 and frame.size == 2 * np.prod(self.shape):  # a raw Y16 byte buffer
            frame = np.ascontiguousarray(frame).reshape(-1).view("<u2")
        if frame.dtype != np.uint16 or frame.size != np.prod(self.shape):
            raise ThermalCameraError(
                f"thermal camera {self.device!r}: a {frame.dtype} {frame.shape} frame is not Lepton Y16 "
                f"{self.shape} (telemetry_rows={self.telemetry_rows}); is TLinear radiometry on and the "
                "stream Y16?"
            )
        return frame.reshape(self.shape).copy()

    def close(self) -> None:
        self._capture.release()

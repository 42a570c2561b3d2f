"""The Lepton driver against a replay capture that behaves like OpenCV's (Y16 as uint16, or as raw bytes):
a frame from the thermal forward model comes back in the plugin's format and gives the same sensor map."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from omnivla.drivers.lepton import LeptonCamera, ThermalCameraError
from omnivla.registry import SENSORS
from omnivla.sensors.thermal_formats import celsius_to_lepton35


class ReplayCapture:
    def __init__(self, frames, opened=True, as_bytes=False) -> None:
        self.frames, self.opened, self.as_bytes, self.props = list(frames), opened, as_bytes, {}

    def isOpened(self):  # noqa: N802  (OpenCV's name)
        return self.opened

    def set(self, prop, value):
        self.props[prop] = value
        return True

    def read(self):
        if not self.frames:
            return False, None
        frame = self.frames.pop(0)
        return True, frame.view(np.uint8).reshape(1, -1) if self.as_bytes else frame

    def release(self):
        self.opened = False


def _lepton_frames(telemetry_rows: int) -> tuple[object, np.ndarray]:
    camera = SENSORS.build(
        "thermal", input_format="lepton35_centikelvin", rows=120, cols=160, telemetry_rows=telemetry_rows
    )
    celsius = np.linspace(18.0, 36.0, 120 * 160, dtype=np.float32).reshape(120, 160)
    native = np.vstack([celsius_to_lepton35(celsius), np.full((telemetry_rows, 160), 7, np.uint16)])
    return camera, native


@pytest.mark.parametrize(("telemetry_rows", "as_bytes"), [(0, False), (2, False), (2, True)])
def test_a_replayed_y16_frame_gives_the_plugins_sensor_map(telemetry_rows, as_bytes):
    camera, native = _lepton_frames(telemetry_rows)
    replay = ReplayCapture([native], as_bytes=as_bytes)
    driver = LeptonCamera(0, telemetry_rows=telemetry_rows, capture=lambda device: replay)
    assert replay.props[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"Y16 ")
    assert replay.props[cv2.CAP_PROP_CONVERT_RGB] == 0  # the 16-bit values, not a picture
    frame = driver.read()
    np.testing.assert_array_equal(frame.centikelvin, native)
    np.testing.assert_array_equal(
        camera.preprocess(frame.centikelvin).values, camera.preprocess(native).values
    )
    with pytest.raises(ThermalCameraError, match="returned no frame"):
        driver.read()  # the stream ended: as if unplugged


def test_an_absent_camera_or_a_non_y16_stream_is_named():
    with pytest.raises(ThermalCameraError, match="no thermal camera at '/dev/video7'"):
        LeptonCamera("/dev/video7", capture=lambda device: ReplayCapture([], opened=False))
    rgb = np.zeros((120, 160, 3), np.uint8)  # CONVERT_RGB ignored by the backend: a colour picture
    driver = LeptonCamera(0, capture=lambda device: ReplayCapture([rgb]))
    with pytest.raises(ThermalCameraError, match=r"is not Lepton Y16 \(120, 160\)"):
        driver.read()

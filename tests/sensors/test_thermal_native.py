"""Real cameras' native frames reach the model as °C: stored as °C, converted the same way at inference."""

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.scene import Gripper, Scene


def empty_scene(ambient_c: float = 24.0) -> Scene:
    return Scene("thermal", (), Gripper(0.0, -0.27, 0.25, 1.0), ambient_c, 7)


def test_lepton_forward_model_gives_centikelvin_and_storage_holds_celsius():
    camera = SENSORS.build("thermal", camera="lepton35")
    native = camera.simulate(empty_scene(24.0))
    assert native.dtype == np.uint16 and native.shape == (120 + camera.telemetry_rows, 160)
    assert abs(float(np.median(native)) - (24.0 + 273.15) * 100) < 50  # within 0.5 K of ambient
    stored = camera.to_storage(native)
    assert stored.shape == camera.raw_spec().shape == (120, 160)
    assert abs(float(np.median(stored)) - 24.0) < 0.5
    assert np.isfinite(camera.image(stored, (60, 80))).all()


def test_celsius_rasters_pass_unchanged():
    camera = SENSORS.build("thermal")
    raster = np.full((24, 32), 31.5, np.float32)
    np.testing.assert_array_equal(camera.to_storage(raster), raster)

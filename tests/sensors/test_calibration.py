"""Rotate + crop + resize calibration and its YAML loader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omnivla.sensors.calibration import (
    CalibrationError,
    RotateCropResize,
    load_calibration,
)
from omnivla.sim.scene import (
    ACOUSTIC_MOUNT,
    MMWAVE_MOUNT,
    THERMAL_MOUNT,
    angular_calibration,
    pinhole_calibration,
)


def test_identity_calibration_is_identity() -> None:
    img = np.random.default_rng(0).normal(size=(12, 16)).astype(np.float32)
    out = RotateCropResize().apply(img, (12, 16))
    assert np.allclose(out, img, atol=1e-5)


def test_rotation_maps_known_point() -> None:
    # 90° counter-clockwise (as displayed): a point right of the centre ends up above it.
    img = np.zeros((21, 21), np.float32)
    img[10, 15] = 1.0
    cal = RotateCropResize(rotation_deg=90.0, interpolation="nearest")
    out = cal.apply(img, (21, 21))
    assert np.unravel_index(np.argmax(out), out.shape) == (5, 10)
    assert np.allclose(cal.sensor_to_rgb(15, 10, (21, 21), (21, 21)), (10, 5), atol=1e-9)


def test_crop_and_resize_maps_known_point() -> None:
    # Crop the top-left quadrant and double it: sensor pixel centre (c, r) -> (2c + 0.5, 2r + 0.5).
    ramp = np.tile(np.arange(16, dtype=np.float32), (12, 1))
    cal = RotateCropResize(crop=(0.0, 0.0, 0.5, 0.5))
    out = cal.apply(ramp, (12, 16))
    u = np.arange(2, 14)
    assert np.allclose(out[3, u], (u + 0.5) / 2 - 0.5, atol=0.02)
    assert np.allclose(cal.sensor_to_rgb(3, 2, (12, 16), (12, 16)), (6.5, 4.5))


def test_outside_fov_is_nan_and_inside_is_not() -> None:
    img = np.ones((10, 10), np.float32)
    out = RotateCropResize(crop=(-0.5, -0.5, 1.5, 1.5)).apply(img, (40, 40))
    assert np.isnan(out[:9]).all() and np.isnan(out[:, :9]).all() and np.isnan(out[31:]).all()
    assert np.allclose(out[11:29, 11:29], 1.0)
    rot = RotateCropResize(rotation_deg=45.0).apply(img, (10, 10))
    assert np.isnan(rot[0, 0]) and np.isnan(rot[-1, -1]) and np.isfinite(rot[5, 5])


def test_nan_in_source_does_not_bleed() -> None:
    img = np.full((10, 10), 5.0, np.float32)
    img[4, 4] = np.nan
    out = RotateCropResize(rotation_deg=7.0).apply(img, (30, 30))
    finite = out[np.isfinite(out)]
    assert np.allclose(finite, 5.0, atol=1e-4) and np.isfinite(out[15 + 6, 15 + 6])


def test_yaml_file_per_sensor_and_single(tmp_path: Path) -> None:
    f = tmp_path / "cal.yaml"
    f.write_text("thermal:\n  rotation_deg: 12\n  crop: [0.1, 0.2, 0.9, 0.8]\nmmwave: {crop: [0, 0, 1, 1]}\n")
    cal = load_calibration(f, "thermal")
    assert cal == RotateCropResize(12.0, (0.1, 0.2, 0.9, 0.8))
    assert load_calibration(str(f), "mmwave").rotation_deg == 0.0
    single = tmp_path / "one.yaml"
    single.write_text("rotation_deg: -3.5\ncrop: [0, 0, 1, 1]\ninterpolation: nearest\n")
    assert load_calibration(single, "acoustic").interpolation == "nearest"


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        load_calibration(missing, "thermal")
    with pytest.raises(CalibrationError, match="nope.yaml"):
        load_calibration(missing, "thermal")


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("thermal: {rotation_deg: 3}\n", "crop"),
        ("thermal: {rotation_deg: abc, crop: [0, 0, 1, 1]}\n", "rotation_deg"),
        ("thermal: {crop: [0, 0, 1]}\n", "crop"),
        ("thermal: {crop: [0.5, 0, 0.2, 1]}\n", "crop"),
        ("thermal: {crop: [0, 0, 1, 1], interpolation: cubic}\n", "interpolation"),
        ("thermal: {crop: [0, 0, 1, 1], rotaton_deg: 3}\n", "rotaton_deg"),
        ("mmwave: {crop: [0, 0, 1, 1]}\n", "crop"),  # no entry for this sensor
    ],
)
def test_bad_field_names_file_and_field(tmp_path: Path, text: str, field: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(CalibrationError) as err:
        load_calibration(f, "thermal")
    assert "bad.yaml" in str(err.value) and field in str(err.value)


def test_dict_errors_name_the_field() -> None:
    with pytest.raises(CalibrationError, match="crop"):
        load_calibration({"rotation_deg": 1.0}, "thermal")
    with pytest.raises(CalibrationError, match="rotation_deg"):
        load_calibration({"rotation_deg": float("nan"), "crop": [0, 0, 1, 1]}, "thermal")


def test_plugin_defaults_match_the_rig_geometry() -> None:
    from omnivla_plugins.sensors import acoustic, mmwave, thermal

    assert pinhole_calibration(**THERMAL_MOUNT) == thermal.DEFAULT_CALIBRATION
    grid = ((-40.0, 40.0), 32, (-40.0, 40.0), 16)
    assert angular_calibration(MMWAVE_MOUNT["mount_xyz"], *grid) == mmwave.DEFAULT_CALIBRATION
    assert angular_calibration(ACOUSTIC_MOUNT["mount_xyz"], *grid) == acoustic.DEFAULT_CALIBRATION


def test_plugin_mount_defaults_match_the_rig() -> None:
    from omnivla.registry import SENSORS

    t, r, a = (SENSORS.build(n) for n in ("thermal", "mmwave", "acoustic"))
    assert (t.mount_xyz, t.mount_yaw_deg, t.fov_deg) == (
        THERMAL_MOUNT["mount_xyz"],
        THERMAL_MOUNT["mount_yaw_deg"],
        THERMAL_MOUNT["fov_deg"],
    )
    assert (t.rows, t.cols) == (THERMAL_MOUNT["rows"], THERMAL_MOUNT["cols"])
    assert r.mount_xyz == MMWAVE_MOUNT["mount_xyz"] and a.mount_xyz == ACOUSTIC_MOUNT["mount_xyz"]


def test_every_calibration_form_meets_the_protocol_and_the_table_names_the_forms():
    from omnivla.sensors.calibration import FORMS, Calibration, load_calibration

    assert set(FORMS) == {"homography", "projection"}  # anything else is rotate + crop + resize
    rotate_crop = load_calibration({"rotation_deg": 5.0, "crop": [0, 0, 1, 1]}, "thermal")
    homography = load_calibration(
        {"homography": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "sensor_hw": [24, 32], "image_hw": [24, 32]}, "x"
    )
    for calibration in (rotate_crop, homography):
        assert isinstance(calibration, Calibration)

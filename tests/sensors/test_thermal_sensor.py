"""Thermal plugin: NaN handling, calibration into the RGB frame, fixed colours."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from omnivla.registry import SENSORS


@pytest.fixture(scope="module")
def cam():
    return SENSORS.build("thermal")


def test_nan_pixels_become_finite_median_and_are_flagged(cam) -> None:
    raw = np.full((24, 32), 25.0, np.float32)
    raw[:3] = 30.0
    raw[5, 5], raw[6, 6], raw[7, 7] = np.nan, np.inf, -np.inf
    m = cam.preprocess(raw)
    assert "nonfinite" in m.flags and np.isfinite(m.values).all()
    assert m.values[5, 5] == m.values[6, 6] == np.median(raw[np.isfinite(raw)])
    assert m.unit == "degC" and m.kind == "pixel"


def test_all_nonfinite_frame_falls_back_to_ambient(cam) -> None:
    m = cam.preprocess(np.full((24, 32), np.nan, np.float32))
    assert {"nonfinite", "all_nonfinite"} <= m.flags and np.all(m.values == cam.ambient_c)


def test_clean_frame_is_untouched(cam) -> None:
    raw = np.random.default_rng(0).uniform(10, 50, (24, 32)).astype(np.float32)
    m = cam.preprocess(raw)
    assert not m.flags and np.array_equal(m.values, raw)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float32, (6, 8), elements=st.floats(width=32, allow_nan=True, allow_infinity=True)))
def test_preprocess_never_returns_nonfinite(raw: np.ndarray) -> None:
    cam = SENSORS.build("thermal")
    assert np.isfinite(cam.preprocess(raw).values).all()


def test_image_is_fixed_range_rgb_with_nan_outside_fov(cam) -> None:
    raw = np.full((24, 32), 30.0, np.float32)
    aligned = cam.calibrate(cam.preprocess(raw), (64, 64))
    assert np.isnan(aligned).any() and np.nanmax(np.abs(aligned - 30.0)) < 1e-3  # rotated FOV leaves corners
    img = cam.colormap(aligned)
    assert img.dtype == np.uint8 and img.shape == (64, 64, 3)
    assert (img[np.isnan(aligned)] == 0).all()
    hotter = cam.image(raw + 5.0, (64, 64))
    ok = np.isfinite(aligned)
    assert not np.array_equal(img[ok], hotter[ok])


def test_bad_shape_rejected(cam) -> None:
    with pytest.raises(ValueError, match="2-D"):
        cam.preprocess(np.zeros((2, 24, 32), np.float32))

"""Fixed-range colormaps."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.sensors.colormaps import FixedColormap, apply_colormap


def test_same_value_same_colour_regardless_of_frame_content() -> None:
    a = np.array([[20.0, 25.0], [30.0, 40.0]], np.float32)
    b = np.array([[25.0, -100.0], [1000.0, 16.0]], np.float32)
    ca, cb = apply_colormap(a, 15, 45), apply_colormap(b, 15, 45)
    assert (ca[0, 1] == cb[0, 0]).all()
    assert (cb[1, 0] == apply_colormap(np.array([[45.0]]), 15, 45)[0, 0]).all()  # clipped to vmax
    assert (cb[0, 1] == apply_colormap(np.array([[15.0]]), 15, 45)[0, 0]).all()  # clipped to vmin


def test_output_is_rgb_uint8_and_nan_colour() -> None:
    v = np.array([[np.nan, 45.0]], np.float32)
    out = FixedColormap(15, 45, "inferno", nan_color=(0, 255, 0))(v)
    assert out.dtype == np.uint8 and out.shape == (1, 2, 3)
    assert tuple(out[0, 0]) == (0, 255, 0)
    r, g, b = out[0, 1]
    assert r > 200 and b < 200  # inferno's top is pale yellow: RGB, not BGR
    assert tuple(apply_colormap(np.array([[np.nan]]), 0, 1)[0, 0]) == (0, 0, 0)  # default NaN colour black


def test_named_maps_and_errors() -> None:
    v = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
    assert not np.array_equal(apply_colormap(v, 0, 1, "turbo"), apply_colormap(v, 0, 1, "jet"))
    with pytest.raises(ValueError, match="inferno"):
        apply_colormap(v, 0, 1, "rainbow-unicorn")
    with pytest.raises(ValueError, match="vmin"):
        FixedColormap(3.0, 3.0)

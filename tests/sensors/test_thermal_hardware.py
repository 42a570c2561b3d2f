"""Thermal cameras: native-format converters and the radiometric forward model."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.thermal_formats import celsius_to_lepton35, lepton35_centikelvin, mlx90640, to_celsius
from omnivla.sensors.thermal_model import apparent_temperature, render


def test_lepton_centikelvin_roundtrip_and_telemetry() -> None:
    assert lepton35_centikelvin(np.full((120, 160), 29815, np.uint16))[0, 0] == pytest.approx(25.0, abs=1e-4)
    c = np.linspace(-10, 120, 120 * 160).reshape(120, 160)
    assert (
        np.abs(lepton35_centikelvin(celsius_to_lepton35(c)) - c).max() <= 0.005 + 2e-5
    )  # half a centikelvin + float32
    framed = np.vstack([celsius_to_lepton35(c), np.zeros((2, 160), np.uint16)])  # telemetry at the end
    assert np.allclose(lepton35_centikelvin(framed, telemetry_rows=2), lepton35_centikelvin(framed[:120]))
    with pytest.raises(ValueError, match=r"\(122, 160\)"):
        lepton35_centikelvin(np.zeros((120, 160)), telemetry_rows=2)


def test_mlx90640_and_unknown_format() -> None:
    flat = np.arange(768, dtype=np.float32) / 10
    img = mlx90640(flat)
    assert img.shape == (24, 32) and img[1, 0] == pytest.approx(3.2)
    with pytest.raises(ValueError, match="768"):
        mlx90640(np.zeros(700))
    with pytest.raises(ValueError, match="input_format"):
        to_celsius(flat, "flir_one")


def test_camera_board_sets_format_and_resolution() -> None:
    cam = SENSORS.build("thermal", camera="lepton35")
    assert cam.raw_spec().shape == (120, 160) and cam.noise_c == 0.05
    degc = cam.convert(np.full((120, 160), 31315, np.uint16))
    assert degc.shape == (120, 160) and degc[5, 5] == pytest.approx(40.0, abs=1e-4)
    assert cam.preprocess(degc).values[0, 0] == pytest.approx(40.0, abs=1e-4)
    assert SENSORS.build("thermal", camera="mlx90640").convert(np.zeros(768)).shape == (24, 32)


def test_emissivity_netd_and_blur() -> None:
    # ε < 1 pulls the reading towards the reflected surroundings: Stefan-Boltzmann mixing of radiance
    t = apparent_temperature(60.0, 0.9, 20.0)
    assert t == pytest.approx(((0.9 * 333.15**4 + 0.1 * 293.15**4) ** 0.25) - 273.15, abs=1e-9)
    assert 55.0 < t < 60.0
    flat = render((120, 160), [], [], [], 24.0, netd_c=0.05, rng=np.random.default_rng(0))
    assert flat.mean() == pytest.approx(24.0, abs=0.005) and flat.std() == pytest.approx(0.05, rel=0.05)
    mask = np.zeros((24, 32), bool)
    mask[10:14, 14:18] = True
    sharp = render((24, 32), [mask], [40.0], [1.0], 20.0)
    blurred = render((24, 32), [mask], [40.0], [1.0], 20.0, blur_sigma_px=1.0)
    assert sharp.max() == pytest.approx(40.0, abs=1e-4) and blurred.max() < 39.0
    assert (blurred - 20).sum() == pytest.approx((sharp - 20).sum(), rel=0.05)  # blur keeps the heat
    with pytest.raises(ValueError, match="emissivity"):
        render((24, 32), [mask], [40.0], [1.5], 20.0)

"""Bad input: a clear error naming the field and the expected value, or a documented, flagged output."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from omnivla.perception.pipeline import build_plugin
from omnivla.registry import SENSORS
from omnivla.sensors.colormaps import DynamicRangeColormap, colormap_lut, make_colormap


@pytest.fixture(scope="module")
def mics():
    return SENSORS.build("acoustic")


@pytest.fixture(scope="module")
def radar():
    return SENSORS.build("mmwave")


def test_audio_errors_name_the_field(mics) -> None:
    with pytest.raises(ValueError, match=r"n_mics = 6"):
        mics.preprocess(np.zeros((1024, 4), np.float32))
    with pytest.raises(ValueError, match=r"n_fft = 512"):
        mics.preprocess(np.zeros((100, 6), np.float32))
    with pytest.raises(ValueError, match=r"sample_rate = 16000"):
        mics.preprocess(np.zeros((1024, 6), np.float32), sample_rate=48000)
    with pytest.raises(ValueError, match="f_min_hz"):
        SENSORS.build("acoustic", f_min_hz=5000.0, f_max_hz=4000.0)
    with pytest.raises(ValueError, match="board"):
        SENSORS.build("acoustic", geometry="no_such_array")
    with pytest.raises(ValueError, match="kind"):
        SENSORS.build("acoustic", geometry="iwr6843isk")


def test_silence_and_nonfinite_audio_are_documented(mics) -> None:
    z = mics.preprocess(np.zeros((1024, 6), np.float32))
    assert z.flags == {"silent"} and np.all(z.values == mics.floor_db)
    x = np.random.default_rng(0).normal(size=(1024, 6)).astype(np.float32)
    x[5, 2], x[9, 0] = np.nan, np.inf
    m = mics.preprocess(x)
    assert "nonfinite" in m.flags and np.isfinite(m.values).all()


def test_radar_errors_name_the_field(radar) -> None:
    with pytest.raises(ValueError, match=r"complex.*\(3, 4, 16, 64\)"):
        radar.preprocess(np.zeros((3, 4, 16, 64), np.float32))
    with pytest.raises(ValueError, match=r"\(3, 4, 16, 64\)"):
        radar.preprocess(np.zeros((3, 3, 16, 64), np.complex64))
    with pytest.raises(ValueError, match="max_range_m"):
        SENSORS.build("mmwave", min_range_m=5.0, max_range_m=6.0)
    with pytest.raises(ValueError, match="combine"):
        SENSORS.build("mmwave", combine="mean")
    with pytest.raises(ValueError, match="tx_positions"):
        SENSORS.build("mmwave", tx_positions=[[0, 0]])


def test_radar_silence_and_nonfinite(radar) -> None:
    z = radar.preprocess(np.zeros(radar.raw_shape, np.complex64))
    assert "silent" in z.flags and np.all(z.values == radar.floor_db)
    x = (np.random.default_rng(1).normal(size=radar.raw_shape) + 0j).astype(np.complex64)
    x[0, 0, 0, 0] = np.nan
    m = radar.preprocess(x)
    assert "nonfinite" in m.flags and np.isfinite(m.values).all()


def test_colormap_options() -> None:
    lut = colormap_lut("ironbow")
    assert lut.shape == (256, 3) and tuple(lut[0]) == (0, 0, 0) and tuple(lut[-1]) == (255, 255, 255)
    peak = DynamicRangeColormap(20.0, "peak", "inferno", (9, 9, 9))
    a = np.array([[0.0, -10.0, -20.0, np.nan]], np.float32)
    assert np.array_equal(peak(a), peak(a + 50))  # relative to the frame's peak
    fixed = make_colormap(0, 1, "jet", (0, 0, 0), dynamic_range_db=20.0, reference_db=0.0)
    out = fixed(a + 50)
    assert np.all(out[0, :3] == colormap_lut("jet")[255]) and tuple(out[0, 3]) == (0, 0, 0)
    with pytest.raises(ValueError, match="dynamic_range_db"):
        DynamicRangeColormap(-3.0)
    with pytest.raises(ValueError, match="reference_db"):
        DynamicRangeColormap(10.0, "max")


_SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@_SETTINGS
@given(
    n=st.integers(0, 1400),
    k=st.integers(1, 8),
    data=st.data(),
)
def test_audio_random_shapes_and_values(mics, n, k, data) -> None:
    x = data.draw(
        arrays(np.float32, (n, k), elements=st.floats(allow_nan=True, allow_infinity=True, width=32))
    )
    try:
        m = mics.preprocess(x)
    except ValueError as exc:
        assert "n_mics" in str(exc) or "n_samples" in str(exc)
        return
    assert m.values.shape == (16, 32) and np.isfinite(m.values).all()


@_SETTINGS
@given(shape=st.sampled_from([(3, 4, 16, 64), (3, 4, 16), (2, 4, 16, 64)]), data=st.data())
def test_radar_random_shapes_and_values(radar, shape, data) -> None:
    el = st.floats(allow_nan=True, allow_infinity=True, width=32)
    re = data.draw(arrays(np.float32, shape, elements=el))
    x = (re + 1j * np.roll(re, 1)).astype(np.complex64)
    try:
        m = radar.preprocess(x)
    except ValueError as exc:
        assert "n_tx, n_rx, n_chirps, n_samples" in str(exc)
        return
    assert np.isfinite(m.values).all() and m.values.min() >= radar.floor_db


# Board precedence, the same for every sensor: explicit arguments > board file > plugin defaults.
def test_explicit_grid_wins_over_the_array_file():
    # respeaker6.yaml: 64 x 32 over +-60 deg; explicit n_az/az range must win, the file's n_el stays
    mics = SENSORS.build("acoustic", geometry="respeaker6", n_az=32, az_min_deg=-40.0, az_max_deg=40.0)
    assert len(mics.azimuth_deg) == 32 and mics.azimuth_deg[0] == -40.0 and mics.azimuth_deg[-1] == 40.0
    assert len(mics.elevation_deg) == 32 and mics.elevation_deg[-1] == 60.0  # from the file
    assert mics.n_mics == 6 and np.isclose(np.hypot(*mics.element_positions[1]), 0.0463, atol=1e-4)


def test_explicit_size_wins_over_the_camera_file():
    lepton = SENSORS.build("thermal", camera="lepton35")
    assert lepton.raw_spec().shape == (120, 160) and lepton.noise_c == 0.05  # FLIR: 160 x 120, NETD 50 mK
    small = SENSORS.build("thermal", camera="lepton35", rows=60, cols=80)
    assert small.raw_spec().shape == (60, 80) and small.input_format == "lepton35_centikelvin"


def test_explicit_chirp_wins_over_the_radar_file_and_a_shorter_sweep_is_reported(caplog):
    isk = SENSORS.build("mmwave", board="iwr6843isk")
    # TI IWR6843ISK profile of the board file: 60.012 MHz/us for 256 samples at 4.4 Msps = 3.49 GHz
    assert np.isclose(isk.bandwidth_hz, 60.012e12 * 256 / 4.4e6)
    with caplog.at_level("WARNING"):
        short = SENSORS.build("mmwave", board="iwr6843isk", n_samples=64)
    assert short.raw_spec().shape[-2] == 64
    assert "0.87 GHz instead of the board's 3.49 GHz" in caplog.text


def test_the_default_configs_leave_a_board_its_own_rig(tmp_path):
    from tests.conftest import compose_config

    cfg = compose_config(["sensor=all", "sensor.mmwave.board=iwr6843isk", "sensor.thermal.camera=lepton35"])
    radar = build_plugin(SENSORS, cfg.sensor.mmwave, "sensor.mmwave")
    thermal = build_plugin(SENSORS, cfg.sensor.thermal, "sensor.thermal")
    assert radar.raw_spec().shape == (3, 4, 64, 256, 2) and np.isclose(
        radar.bandwidth_hz / 1e9, 3.49, atol=0.01
    )
    assert thermal.raw_spec().shape == (120, 160)


def test_a_default_calibration_is_not_kept_for_another_grid():
    from omnivla.sensors.calibration import CalibrationError

    mics = SENSORS.build("acoustic", geometry="respeaker6")  # +-60 deg; the default was fitted for +-40
    with pytest.raises(
        CalibrationError, match=r"sensor 'acoustic'.*\[-40, 40\].*\[-60, 60\].*sensor\.acoustic\.calibration"
    ):
        mics.calibrate(mics.preprocess(np.zeros((1024, 6), np.float32)), (64, 64))
    finer = SENSORS.build("acoustic", n_az=64, n_el=32)  # same extent, finer grid: the crop still fits
    finer.calibrate(finer.preprocess(np.zeros((1024, 6), np.float32)), (64, 64))
    own = SENSORS.build(
        "acoustic", geometry="respeaker6", calibration={"rotation_deg": 0.0, "crop": [0, 0, 1, 1]}
    )
    own.calibrate(own.preprocess(np.zeros((1024, 6), np.float32)), (64, 64))

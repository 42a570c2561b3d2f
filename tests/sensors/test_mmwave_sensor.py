"""mmWave radar plugin: angle and range of targets, storage, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.beamforming import SPEED_OF_LIGHT
from omnivla.sensors.scene import Gripper, Scene, SceneObject, world_to_angles, world_to_array


@pytest.fixture(scope="module")
def radar():
    return SENSORS.build("mmwave")


def _far_field_frame(radar, az: float, el: float, rng_m: float) -> np.ndarray:
    """One point target in the TI convention: beat at range bin R/ΔR, element phase -2π v·u / λ."""
    th, ph = np.deg2rad(az), np.deg2rad(el)
    v = radar.element_positions
    elem = np.exp(-2j * np.pi / radar.wavelength * (v[:, 0] * np.cos(ph) * np.sin(th) + v[:, 1] * np.sin(ph)))
    n = np.arange(radar.n_samples) / radar.n_samples
    beat = np.exp(2j * np.pi * rng_m / radar.range_resolution * n)
    frame = elem.reshape(radar.n_tx, radar.n_rx, 1, 1) * beat
    return np.broadcast_to(frame, radar.raw_shape).astype(np.complex64)


def _peak(m) -> tuple[float, float]:
    i, j = np.unravel_index(np.argmax(m.values), m.values.shape)
    return float(m.azimuth_deg[j]), float(m.elevation_deg[i])


def test_target_at_20_deg_azimuth_peaks_there(radar) -> None:
    m = radar.preprocess(_far_field_frame(radar, 20.0, 0.0, 0.6))
    az, el = _peak(m)
    step_az = np.diff(m.azimuth_deg)[0]
    step_el = np.diff(m.elevation_deg)[0]
    assert abs(az - 20.0) <= step_az and abs(el) <= step_el
    assert m.unit == "dB" and m.kind == "angular" and not m.flags


def test_elevation_resolves_too(radar) -> None:
    m = radar.preprocess(_far_field_frame(radar, -10.0, 25.0, 0.6))
    az, el = _peak(m)
    assert abs(az + 10.0) <= np.diff(m.azimuth_deg)[0] and abs(el - 25.0) <= np.diff(m.elevation_deg)[0]


def _point_scene(x: float, y: float, z: float, amp: float = 1.0) -> Scene:
    obj = SceneObject("item", "disc", x, y, (0.02, 0.02), z, radar_amplitude=amp)
    return Scene("mmwave", (obj,), Gripper(0.0, -0.27, 0.25, 1.0), noise_seed=3)


def test_simulated_point_has_right_range_and_angle(radar) -> None:
    p = (0.15, 0.1, 0.05)
    raw = radar.simulate(_point_scene(*p))
    ranges, power = radar.range_profile(raw)
    true_range = float(np.linalg.norm(world_to_array(np.array([p]), radar.mount_xyz)))
    assert abs(ranges[np.argmax(power)] - true_range) <= radar.range_resolution
    az_true, el_true = world_to_angles(np.array(p), radar.mount_xyz)
    m = radar.preprocess(raw)
    az, el = _peak(m)
    assert abs(az - az_true) <= np.diff(m.azimuth_deg)[0] and abs(el - el_true) <= np.diff(m.elevation_deg)[0]


def test_range_bin_matches_beat_frequency(radar) -> None:
    for r in (0.3, 0.62, 0.9):
        ranges, power = radar.range_profile(_far_field_frame(radar, 0.0, 0.0, r))
        assert abs(ranges[np.argmax(power)] - r) <= radar.range_resolution
    assert np.isclose(radar.range_resolution, SPEED_OF_LIGHT / (2 * radar.bandwidth_hz))


def test_storage_roundtrip_and_real_input_rejected(radar) -> None:
    raw = radar.simulate(_point_scene(0.0, 0.0, 0.05))
    stored = radar.to_storage(raw)
    assert stored.dtype == np.float32 and stored.shape == radar.raw_spec().shape
    assert np.array_equal(radar.from_storage(stored), raw)
    with pytest.raises(ValueError, match="complex"):
        radar.preprocess(stored)
    with pytest.raises(ValueError, match="complex"):
        radar.preprocess(raw.real)
    with pytest.raises(ValueError, match="n_chirps"):
        radar.preprocess(raw[:, :, :3])


def test_clutter_removal_removes_static_scene() -> None:
    on = SENSORS.build("mmwave", clutter_removal=True, noise_std=0.0)
    off = SENSORS.build("mmwave", noise_std=0.0)
    raw = off.simulate(_point_scene(0.0, 0.05, 0.05))
    assert on.preprocess(raw).values.max() < off.preprocess(raw).values.max() - 60


def test_nonfinite_and_zero_frames_are_flagged(radar) -> None:
    raw = radar.simulate(_point_scene(0.0, 0.0, 0.05))
    raw[0, 0, 0, :4] = np.nan
    m = radar.preprocess(raw)
    assert "nonfinite" in m.flags and np.isfinite(m.values).all()
    z = radar.preprocess(np.zeros(radar.raw_shape, np.complex64))
    assert "silent" in z.flags and np.allclose(z.values, radar.floor_db)

"""Microphone-array plugin: direction of a source, bad inputs, silence."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.scene import Gripper, Scene, SceneObject, world_to_angles


@pytest.fixture(scope="module")
def mics():
    return SENSORS.build("acoustic")


def _plane_wave_audio(mics, az: float, el: float) -> np.ndarray:
    """Tones on FFT bins arriving from (az, el): mic k leads by p_k·u / c (exact, frequency domain)."""
    n, fs = mics.n_samples, mics.sample_rate
    th, ph = np.deg2rad(az), np.deg2rad(el)
    p = mics.element_positions
    lead = (p[:, 0] * np.cos(ph) * np.sin(th) + p[:, 1] * np.sin(ph)) / mics.speed_of_sound
    freqs = np.fft.rfftfreq(n, 1 / fs)
    spec = np.zeros(freqs.size, complex)
    for f in (1500.0, 2500.0, 3500.0):
        spec[int(round(f * n / fs))] = n / 2
    x = np.fft.irfft(spec[None] * np.exp(2j * np.pi * freqs[None] * lead[:, None]), n=n, axis=1).T
    return x.astype(np.float32)


def _peak(m) -> tuple[float, float]:
    i, j = np.unravel_index(np.argmax(m.values), m.values.shape)
    return float(m.azimuth_deg[j]), float(m.elevation_deg[i])


def test_source_at_20_deg_azimuth_peaks_there(mics) -> None:
    m = mics.preprocess(_plane_wave_audio(mics, 20.0, 0.0))
    az, el = _peak(m)
    assert abs(az - 20.0) <= np.diff(m.azimuth_deg)[0] and abs(el) <= np.diff(m.elevation_deg)[0]
    assert m.unit == "dB" and m.kind == "angular" and not m.flags


def test_simulated_phone_peaks_at_its_direction(mics) -> None:
    p = (-0.12, 0.1, 0.012)
    phone = SceneObject(
        "phone", "rect", *p[:2], (0.03, 0.05), p[2], tones_hz=(2000.0, 2800.0, 3600.0), sound_amplitude=1.0
    )
    scene = Scene("acoustic", (phone,), Gripper(0.0, -0.27, 0.25, 1.0), noise_seed=1)
    m = mics.preprocess(mics.simulate(scene))
    az, el = _peak(m)
    az_true, el_true = world_to_angles(np.array(p), mics.mount_xyz)
    assert abs(az - az_true) <= np.diff(m.azimuth_deg)[0] and abs(el - el_true) <= np.diff(m.elevation_deg)[0]


def test_channel_mismatch_names_field_and_expected(mics) -> None:
    with pytest.raises(ValueError, match=r"n_mics.*6"):
        mics.preprocess(np.zeros((1024, 4), np.float32))


def test_short_audio_names_field_and_expected(mics) -> None:
    with pytest.raises(ValueError, match=r"n_samples.*512"):
        mics.preprocess(np.ones((100, 6), np.float32))


def test_silent_audio_is_flat_at_floor_and_flagged(mics) -> None:
    m = mics.preprocess(np.zeros((1024, 6), np.float32))
    assert "silent" in m.flags and np.all(m.values == mics.floor_db)


def test_nonfinite_samples_are_zeroed_and_flagged(mics) -> None:
    x = _plane_wave_audio(mics, 0.0, 0.0)
    x[10:20, 2] = np.inf
    m = mics.preprocess(x)
    assert "nonfinite" in m.flags and np.isfinite(m.values).all()

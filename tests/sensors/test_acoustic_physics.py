"""Microphone array (ReSpeaker 6-mic, 64x32 grid): localisation with the forward model, PHAT, torch."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.registry import SENSORS
from omnivla.sensors.audio_model import ringtone, simulate_sources


@pytest.fixture(scope="module")
def mics():
    return SENSORS.build("acoustic", geometry="respeaker6", n_samples=2048)


def _source(az: float, el: float, r: float = 2.0) -> np.ndarray:
    th, ph = np.deg2rad(az), np.deg2rad(el)
    return r * np.array([np.cos(ph) * np.sin(th), np.sin(ph), np.cos(ph) * np.cos(th)])


def _audio(mics, az, el, snr_db=None, seed=0, broadband=False):
    """A ringtone, or white noise (PHAT whitens every bin: it needs energy in all of them)."""
    wave = ringtone((2000.0, 2800.0, 3600.0), 4096, mics.sample_rate)
    if broadband:
        wave = np.random.default_rng(100 + seed).normal(size=4096)
    rng = np.random.default_rng(seed)
    return simulate_sources(
        mics.element_positions, [(_source(az, el), wave)], mics.sample_rate, 2048, snr_db, rng=rng
    )


def _peak(m):
    i, j = np.unravel_index(np.argmax(m.values), m.values.shape)
    return m.azimuth_deg[j], m.elevation_deg[i]


def test_respeaker_geometry(mics) -> None:
    assert mics.n_mics == 6 and mics.sample_rate == 16000
    assert np.allclose(np.linalg.norm(mics.element_positions, axis=1), 0.0463, atol=1e-5)
    assert len(mics.azimuth_deg) == 64 and len(mics.elevation_deg) == 32


def test_fractional_delays_are_exact(mics) -> None:
    fs = mics.sample_rate
    wave = np.random.default_rng(0).normal(size=4096)
    src = np.array([0.0, 0.0, 1.0])
    out = simulate_sources(mics.element_positions, [(src, wave)], fs, 2048)
    r = np.linalg.norm(src - np.hstack([mics.element_positions, np.zeros((6, 1))]), axis=1)
    # all mics are equidistant from a boresight source: identical signals, 1/r amplitude
    assert np.allclose(out[:, 0], out[:, 3], atol=1e-5)
    assert np.isclose(np.std(out[:2000, 0]) * r[0], np.std(wave[:2000]), rtol=0.02)


@pytest.mark.parametrize("phat", [False, True])
def test_localisation_over_the_fov(mics, phat) -> None:
    sensor = mics if not phat else SENSORS.build("acoustic", geometry="respeaker6", n_samples=2048, phat=True)
    step_az, step_el = np.diff(sensor.azimuth_deg)[0], np.diff(sensor.elevation_deg)[0]
    errors = []
    for n, (az, el) in enumerate((a, e) for a in (-45.0, -20.0, 0.0, 25.0, 45.0) for e in (-30.0, 0.0, 30.0)):
        paz, pel = _peak(sensor.preprocess(_audio(sensor, az, el, broadband=phat)))
        assert abs(paz - az) <= step_az and abs(pel - el) <= step_el
        paz, pel = _peak(sensor.preprocess(_audio(sensor, az, el, snr_db=10.0, seed=n, broadband=phat)))
        errors.append(abs(paz - az))
    assert np.median(errors) <= 0.1 * sensor.beamwidth_deg


def test_band_selects_the_ringtone(mics) -> None:
    """A loud 300 Hz hum elsewhere does not move the map of a band set to the ringtone's tones."""
    ring = SENSORS.build("acoustic", geometry="respeaker6", n_samples=2048, f_min_hz=1900, f_max_hz=3700)
    t = np.arange(4096) / 16000
    hum = 20 * np.sin(2 * np.pi * 300 * t)
    wave = ringtone((2000.0, 2800.0, 3600.0), 4096, 16000)
    audio = simulate_sources(
        ring.element_positions, [(_source(30, 0), wave), (_source(-40, 0), hum)], 16000, 2048
    )
    paz, _ = _peak(ring.preprocess(audio))
    assert abs(paz - 30) <= np.diff(ring.azimuth_deg)[0]


def test_numpy_and_torch_agree(mics) -> None:
    torch = pytest.importorskip("torch")
    batch = np.stack([_audio(mics, a, 10.0, snr_db=10, seed=k) for k, a in enumerate((-30.0, 5.0))])
    ref = mics.maps(batch)
    assert np.abs(ref[0] - mics.preprocess(batch[0]).values).max() < 1e-3
    got = mics.maps(torch.as_tensor(batch), backend="torch").numpy()
    assert np.abs(got - ref).max() < 0.01


def test_reverb_needs_pyroomacoustics_or_runs(mics) -> None:
    from omnivla.sensors.audio_model import simulate_room

    try:
        import pyroomacoustics  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pyroomacoustics"):
            simulate_room(np.zeros((6, 3)), [], 16000, 1024, (4, 4, 3), 0.3)
        return
    pos = np.array([2.0, 2.0, 1.0]) + np.hstack([mics.element_positions, np.zeros((6, 1))])
    src = np.array([2.0, 2.0, 1.0]) + _source(30.0, 0.0, 1.0)
    wave = ringtone((2000.0, 2800.0, 3600.0), 4096, 16000)
    out = simulate_room(pos, [(src, wave)], 16000, 2048, (4.0, 4.0, 3.0), 0.2)
    assert out.shape == (2048, 6) and np.abs(out).max() > 0

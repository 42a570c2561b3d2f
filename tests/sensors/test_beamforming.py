"""Delay-and-sum core: eq. 1 against a direct loop, and peaks where the sources are."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.sensors.beamforming import (
    broadband_steering,
    db,
    narrowband_map,
    srp_power,
    steering_matrix,
)

LAMBDA = 0.005


def _planar(n_x: int = 4, n_y: int = 3, spacing: float = LAMBDA / 2) -> np.ndarray:
    gx, gy = np.meshgrid(np.arange(n_x) * spacing, np.arange(n_y) * spacing)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def _plane_wave(pos: np.ndarray, az: float, el: float, wavelength: float) -> np.ndarray:
    """Element signals of a plane wave from (az, el): exp(+jΦ_k), the phase eq. 1 removes."""
    th, ph = np.deg2rad(az), np.deg2rad(el)
    return np.exp(2j * np.pi / wavelength * (pos[:, 0] * np.cos(ph) * np.sin(th) + pos[:, 1] * np.sin(ph)))


def test_narrowband_matches_direct_loop() -> None:
    rng = np.random.default_rng(0)
    pos = rng.uniform(-0.01, 0.01, size=(7, 2))
    x = rng.normal(size=7) + 1j * rng.normal(size=7)  # A_k e^{jψ_k}
    az, el = np.array([-30.0, 0.0, 12.5, 41.0]), np.array([-20.0, 5.0, 33.0])
    got = narrowband_map(x, pos, az, el, LAMBDA)
    for i, phi in enumerate(np.deg2rad(el)):
        for j, theta in enumerate(np.deg2rad(az)):
            s = 0j
            for k in range(len(x)):
                big_phi = (
                    2 * np.pi / LAMBDA * (pos[k, 0] * np.cos(phi) * np.sin(theta) + pos[k, 1] * np.sin(phi))
                )
                s += x[k] * np.exp(-1j * big_phi)
            assert np.isclose(got[i, j], 20 * np.log10(abs(s)), atol=1e-3)


def test_narrowband_peaks_at_source_direction() -> None:
    pos = _planar()
    az, el = np.linspace(-60, 60, 121), np.linspace(-60, 60, 121)
    m = narrowband_map(_plane_wave(pos, 20.0, -10.0, LAMBDA), pos, az, el, LAMBDA)
    i, j = np.unravel_index(np.argmax(m), m.shape)
    assert (az[j], el[i]) == (20.0, -10.0)
    assert np.isclose(m.max(), 20 * np.log10(len(pos)), atol=1e-3)  # coherent gain K


def test_batched_snapshots_equal_single() -> None:
    pos = _planar()
    az, el = np.linspace(-40, 40, 9), np.linspace(-30, 30, 5)
    xs = np.stack([_plane_wave(pos, a, 0.0, LAMBDA) for a in (-20.0, 0.0, 30.0)])
    batch = narrowband_map(xs, pos, az, el, LAMBDA)
    for b in range(3):
        single = narrowband_map(xs[b], pos, az, el, LAMBDA)
        assert np.allclose(
            10 ** (batch[b] / 20), 10 ** (single / 20), atol=1e-3
        )  # linear: nulls are noisy in dB


def test_srp_is_sum_of_narrowband_powers() -> None:
    rng = np.random.default_rng(1)
    pos = rng.uniform(-0.05, 0.05, size=(6, 2))
    az, el = np.linspace(-40, 40, 7), np.linspace(-40, 40, 4)
    freqs = np.array([600.0, 1500.0, 3300.0])
    spectra = rng.normal(size=(2, 3, 6)) + 1j * rng.normal(size=(2, 3, 6))
    got = srp_power(spectra.astype(np.complex64), broadband_steering(pos, az, el, freqs, 343.0))
    want = np.zeros(len(az) * len(el))
    for b, f in enumerate(freqs):
        w = steering_matrix(pos, az, el, 343.0 / f)
        for fr in range(2):
            want += np.abs(w @ spectra[fr, b]) ** 2
    assert np.allclose(got, want, rtol=1e-4)


def test_steering_is_cached_and_read_only() -> None:
    pos = _planar()
    az, el = np.linspace(-40, 40, 8), np.linspace(-40, 40, 4)
    a, b = steering_matrix(pos, az, el, LAMBDA), steering_matrix(pos.copy(), az.copy(), el.copy(), LAMBDA)
    assert a is b and not a.flags.writeable


def test_beamformers_are_cached_like_the_steering() -> None:
    from omnivla.sensors.beamforming import _cached_beamformer, narrowband_beamformer

    pos = _planar()
    az, el = np.linspace(-40, 40, 8), np.linspace(-40, 40, 4)
    bf = narrowband_beamformer(pos, az, el, LAMBDA)
    assert bf is narrowband_beamformer(pos.copy(), az.copy(), el.copy(), LAMBDA)
    assert _cached_beamformer.cache_info().maxsize is not None  # bounded: old geometries are evicted
    p = bf.power(np.ones((2, bf.n_features), np.float32))
    assert p.shape == (2, len(az) * len(el))


def test_csm_beamformer_equals_direct_and_eq1_loop() -> None:
    """w^H R w (low-rank CSM form) == the eq. 1 loop for a single-frequency plane wave, and == srp_power."""
    from omnivla.sensors.beamforming import broadband_beamformer, csm_features, narrowband_beamformer

    pos = _planar()
    az, el = np.linspace(-60, 60, 64), np.linspace(-40, 40, 32)
    x = _plane_wave(pos, 17.0, -8.0, LAMBDA) * (1.0 + 0.3j)
    bf = narrowband_beamformer(pos, az, el, LAMBDA)
    got = 10 * np.log10(bf.power(csm_features(x[None, None, :].astype(np.complex64)))).reshape(32, 64)
    for i, j in ((0, 0), (10, 40), (31, 63), (int(np.argmin(abs(el + 8))), int(np.argmin(abs(az - 17))))):
        phi, theta = np.deg2rad(el[i]), np.deg2rad(az[j])
        s = sum(
            x[k]
            * np.exp(
                -1j * 2 * np.pi / LAMBDA * (pos[k, 0] * np.cos(phi) * np.sin(theta) + pos[k, 1] * np.sin(phi))
            )
            for k in range(len(pos))
        )
        assert abs(got[i, j] - 20 * np.log10(abs(s))) < 0.01
    rng = np.random.default_rng(3)
    freqs = np.linspace(500, 4000, 40)
    mic = rng.uniform(-0.05, 0.05, (6, 2))
    wb = broadband_steering(mic, az, el, freqs)
    spec = (rng.normal(size=(5, 40, 6)) + 1j * rng.normal(size=(5, 40, 6))).astype(np.complex64)
    p_csm = broadband_beamformer(mic, az, el, freqs).power(csm_features(spec))
    assert np.abs(10 * np.log10(p_csm / srp_power(spec, wb))).max() < 0.01


def test_csm_numpy_and_torch_agree() -> None:
    import pytest

    torch = pytest.importorskip("torch")
    from omnivla.sensors.beamforming import broadband_beamformer, csm_features

    rng = np.random.default_rng(4)
    mic = rng.uniform(-0.05, 0.05, (6, 2))
    grid = (np.linspace(-60, 60, 64), np.linspace(-60, 60, 32), np.linspace(500, 4000, 30))
    spec = (rng.normal(size=(3, 4, 30, 6)) + 1j * rng.normal(size=(3, 4, 30, 6))).astype(np.complex64)
    bf = broadband_beamformer(mic, *grid)
    a = 10 * np.log10(bf.power(csm_features(spec, phat=True)))
    b = 10 * torch.log10(bf.power(csm_features(torch.as_tensor(spec), phat=True))).numpy()
    assert a.shape == (3, 2048) and np.abs(a - b).max() < 0.01


@pytest.mark.parametrize("floor_db", [-120.0, -100.0, -60.0, -37.5])
def test_db_is_never_below_its_floor_in_float32_or_torch(floor_db) -> None:
    """10^(floor/10) rounded to float32 has a log just below the floor (-120.00001 for -120): the floor
    holds exactly, for zero and tiny powers, in NumPy float32 and float64 and in torch."""
    import torch

    power = np.array([0.0, 1e-30, 10.0 ** (floor_db / 10.0), 1.0])
    for values in (db(power.astype(np.float32), floor_db), db(power, floor_db)):
        assert values.dtype == np.float32 and values.min() == np.float32(floor_db)
        assert values[-1] == 0.0
    values = db(torch.as_tensor(power, dtype=torch.float32), floor_db)
    assert values.min().item() == np.float32(floor_db) and values[-1].item() == 0.0

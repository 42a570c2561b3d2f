"""Delay-and-sum beamforming shared by the mmWave radar and the microphone array (paper eq. 1).

Convention (DESIGN.md): the array lies in the x-y plane (x right, y up), boresight +z. A direction at
azimuth θ, elevation φ is u = (cos φ sin θ, sin φ, cos φ cos θ); element k at (x_k, y_k) sees the phase
Φ_k = (2π/λ)(x_k cos φ sin θ + y_k sin φ). A plane wave from u therefore reaches element k as
x_k ∝ exp(+jΦ_k) (it arrives earlier by p_k·u / c), and the beamformer weights it with exp(-jΦ_k).

Steering matrices depend only on (geometry, grid, wavelength or frequencies), so they are computed once and
cached; a map is then one matrix product over all snapshots (frames, chirps, range bins) at once.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

SPEED_OF_LIGHT = 299_792_458.0
SPEED_OF_SOUND = 343.0


def direction_cosines(az_deg: np.ndarray, el_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u_x, u_y) on the grid, each (n_el, n_az): u_x = cos φ sin θ, u_y = sin φ (rows = elevation)."""
    az = np.deg2rad(np.asarray(az_deg, dtype=np.float64))[None, :]
    el = np.deg2rad(np.asarray(el_deg, dtype=np.float64))[:, None]
    return np.cos(el) * np.sin(az), np.broadcast_to(np.sin(el), (el.shape[0], az.shape[1]))


def path_differences(positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray) -> np.ndarray:
    """p_k · u in metres for every grid direction, (n_el * n_az, K), directions in row-major grid order."""
    pos = _as_positions(positions)
    ux, uy = direction_cosines(az_deg, el_deg)
    return ux.reshape(-1, 1) * pos[None, :, 0] + uy.reshape(-1, 1) * pos[None, :, 1]


def steering_matrix(
    positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray, wavelength: float
) -> np.ndarray:
    """Narrowband weights exp(-jΦ_k), complex64 (n_el * n_az, K); cached per geometry, grid and λ."""
    if not wavelength > 0:
        raise ValueError(f"wavelength must be > 0 metres, got {wavelength!r}")
    return _cached(_key(positions), _key(az_deg), _key(el_deg), (float(wavelength),), "narrow")


def broadband_steering(
    positions: np.ndarray,
    az_deg: np.ndarray,
    el_deg: np.ndarray,
    freqs_hz: np.ndarray,
    speed: float = SPEED_OF_SOUND,
) -> np.ndarray:
    """Per-frequency weights exp(-j 2π f p·u / c), complex64 (n_freq, n_el * n_az, K); cached."""
    freqs = tuple(float(f) for f in np.asarray(freqs_hz, dtype=np.float64).ravel())
    return _cached(_key(positions), _key(az_deg), _key(el_deg), (*freqs, float(speed)), "broad")


def beam_power(snapshots: np.ndarray, steering: np.ndarray) -> np.ndarray:
    """|Σ_k x_k exp(-jΦ_k)|² for every snapshot and direction: (..., K) x (D, K) -> (..., D)."""
    y = np.asarray(snapshots) @ steering.T
    return y.real**2 + y.imag**2


def summed_beam_power(snapshots: np.ndarray, steering: np.ndarray) -> np.ndarray:
    """Σ_snapshots |Σ_k x_k exp(-jΦ_k)|² via the K x K sample covariance: (S, K) x (D, K) -> (D,).

    Equal to ``beam_power(...).sum(0)`` but costs D K² instead of S D K, so many snapshots are cheap.
    """
    x = np.asarray(snapshots).reshape(-1, steering.shape[1])
    cov = x.T @ x.conj()  # R_kl = Σ_s x_sk conj(x_sl)
    return np.einsum("dk,kl,dl->d", steering, cov, steering.conj(), optimize=True).real


def narrowband_map(
    x: np.ndarray, positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray, wavelength: float
) -> np.ndarray:
    """Paper eq. 1 for x (K,) or a batch (..., K): 20 log10 |Σ x_k e^{-jΦ_k}| -> (..., n_el, n_az)."""
    steer = steering_matrix(positions, az_deg, el_deg, wavelength)
    amp = np.sqrt(beam_power(x, steer))
    out = 20.0 * np.log10(np.maximum(amp, np.finfo(np.float64).tiny))
    return out.reshape(*out.shape[:-1], len(el_deg), len(az_deg))


def srp_power(spectra: np.ndarray, steering: np.ndarray) -> np.ndarray:
    """Broadband steered-response power Σ_frames Σ_bins |w_b^H x_{f,b}|²: (F, B, K) x (B, D, K) -> (D,)."""
    spec = np.asarray(spectra)
    if spec.ndim != 3 or spec.shape[1:] != (steering.shape[0], steering.shape[2]):
        raise ValueError(
            f"spectra must be (frames, {steering.shape[0]} bins, {steering.shape[2]} elements), "
            f"got {spec.shape}"
        )
    # One batched matmul per frequency bin: (B, F, K) @ (B, K, D) -> (B, F, D).
    y = np.matmul(spec.transpose(1, 0, 2), steering.transpose(0, 2, 1))
    return (y.real**2 + y.imag**2).sum(axis=(0, 1))


def power_to_db(power: np.ndarray, floor_db: float) -> np.ndarray:
    """10 log10(power), never below ``floor_db`` (so silence and zeros give a finite floor, not -inf)."""
    floor = 10.0 ** (floor_db / 10.0)
    return (10.0 * np.log10(np.maximum(power, floor))).astype(np.float32)


def _as_positions(positions: np.ndarray) -> np.ndarray:
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"element positions must be (K, 2) metres in the array's x-y plane, got {pos.shape}")
    return pos


def _key(a: np.ndarray) -> tuple[tuple[int, ...], bytes]:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    return arr.shape, arr.tobytes()


def _unkey(k: tuple[tuple[int, ...], bytes]) -> np.ndarray:
    return np.frombuffer(k[1], dtype=np.float64).reshape(k[0])


@lru_cache(maxsize=32)
def _cached(pos_k, az_k, el_k, params: tuple[float, ...], mode: str) -> np.ndarray:
    delays = path_differences(_unkey(pos_k), _unkey(az_k), _unkey(el_k))  # (D, K) metres
    if mode == "narrow":
        out = np.exp(-2j * np.pi * delays / params[0])
    else:
        freqs, speed = np.asarray(params[:-1]), params[-1]
        out = np.exp(-2j * np.pi * freqs[:, None, None] * delays[None] / speed)
    out = out.astype(np.complex64)
    out.setflags(write=False)  # shared through the cache: nobody may modify it
    return out

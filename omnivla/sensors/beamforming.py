"""Delay-and-sum beamforming shared by the mmWave radar and the microphone array (paper eq. 1).

Convention (paper eq. 1; omnivla.sensors.scene): the array lies in the x-y plane (x right, y up), boresight
+z. A direction at azimuth θ, elevation φ is u = (cos φ sin θ, sin φ, cos φ cos θ); element k at (x_k, y_k)
sees the phase Φ_k = (2π/λ)(x_k cos φ sin θ + y_k sin φ). A plane wave from u therefore reaches element k as
x_k ∝ exp(+jΦ_k) (it arrives earlier by p_k·u / c), and the beamformer weights it with exp(-jΦ_k).

Steering matrices depend only on (geometry, grid, wavelength or frequencies), so they are computed once and
cached; a map is then one matrix product over all snapshots (frames, chirps, range bins) at once.
"""

from __future__ import annotations

from collections.abc import Callable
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
    return _cached(*_narrow_key(positions, az_deg, el_deg, wavelength))


def broadband_steering(
    positions: np.ndarray,
    az_deg: np.ndarray,
    el_deg: np.ndarray,
    freqs_hz: np.ndarray,
    speed: float = SPEED_OF_SOUND,
) -> np.ndarray:
    """Per-frequency weights exp(-j 2π f p·u / c), complex64 (n_freq, n_el * n_az, K); cached."""
    return _cached(*_broad_key(positions, az_deg, el_deg, freqs_hz, speed))


def beam_power(snapshots: np.ndarray, steering: np.ndarray) -> np.ndarray:
    """|Σ_k x_k exp(-jΦ_k)|² for every snapshot and direction: (..., K) x (D, K) -> (..., D)."""
    y = np.asarray(snapshots) @ steering.T
    return y.real**2 + y.imag**2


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


def rescaled_if_overflowed(
    values: np.ndarray, x: np.ndarray, db_map: Callable[[np.ndarray], np.ndarray], flags: set[str]
) -> np.ndarray:
    """``values``, the dB map of samples ``x``, when finite. Else float32 powers overflowed on huge samples:
    ``db_map(x / peak)`` (non-finite samples as 0) plus the gain 20 log10(peak), and flag "rescaled"."""
    if np.isfinite(values).all():
        return values
    x = np.where(np.isfinite(x), x, 0)
    peak = float(np.abs(x).max())
    values = db_map(x / peak) + np.float32(20 * np.log10(peak))
    flags.add("rescaled")
    return values


def power_to_db(power: np.ndarray, floor_db: float) -> np.ndarray:
    """10 log10(power), never below ``floor_db`` (so silence and zeros give a finite floor, not -inf)."""
    floor = 10.0 ** (floor_db / 10.0)
    # the floor is applied in dB as well: float32 powers round 10^(floor/10) so that its log can land just
    # below the floor (-120.00001 for -120)
    values = (10.0 * np.log10(np.maximum(power, floor))).astype(np.float32)
    return np.maximum(values, np.float32(floor_db))


def _as_positions(positions: np.ndarray) -> np.ndarray:
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"element positions must be (K, 2) metres in the array's x-y plane, got {pos.shape}")
    return pos


def _narrow_key(positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray, wavelength: float) -> tuple:
    """The cache key of :func:`steering_matrix` (and :func:`narrowband_beamformer`)."""
    if not wavelength > 0:
        raise ValueError(f"wavelength must be > 0 metres, got {wavelength!r}")
    return _key(positions), _key(az_deg), _key(el_deg), (float(wavelength),), "narrow"


def _broad_key(
    positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray, freqs_hz: np.ndarray, speed: float
) -> tuple:
    """The cache key of :func:`broadband_steering` (and :func:`broadband_beamformer`)."""
    freqs = tuple(float(f) for f in np.asarray(freqs_hz, dtype=np.float64).ravel())
    return _key(positions), _key(az_deg), _key(el_deg), (*freqs, float(speed)), "broad"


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


# --------------------------------------------------------------------------------------------------------
# Cross-spectral-matrix (CSM) formulation, batched, NumPy or torch.
#
# P_d = Σ_b w_bd^T R_b conj(w_bd) with R_b,kl = Σ_snapshots x_k conj(x_l) (the (K, K) CSM of bin b). R is
# Hermitian, so P_d is linear in K² real numbers per bin (diagonal, Re and Im of the upper triangle):
# P = feats @ A with A real (B K², D). A is smooth in frequency and direction and has a low numerical rank
# (≈ 60 for the 6-mic array over 113 bins and 2048 directions), so it is stored as U (Q, r) @ V (r, D) and a
# map costs (Q + D) r multiply-adds instead of Q D, exact to float32 precision (relative tolerance 1e-7).


def csm_features(spectra, phat: bool = False):
    """Snapshots (..., S, B, K) complex -> CSM features (..., B K²) real; NumPy or torch in, same out.

    ``phat`` whitens every element's spectrum to unit magnitude first (SRP-PHAT).
    """
    if _is_torch(spectra):
        import torch

        x = spectra
        if phat:
            x = x / torch.clamp(x.abs(), min=1e-20)
        r = torch.einsum("...sbk,...sbl->...bkl", x, x.conj())
        k = r.shape[-1]
        iu = torch.triu_indices(k, k, 1, device=r.device)
        diag = torch.diagonal(r, dim1=-2, dim2=-1).real
        up = r[..., iu[0], iu[1]]
        feats = torch.cat([diag, up.real, up.imag], dim=-1)
        return feats.reshape(*feats.shape[:-2], -1)
    x = np.asarray(spectra)
    if phat:
        x = x / np.maximum(np.abs(x), 1e-20)
    xt = np.swapaxes(x, -3, -2)  # (..., B, S, K)
    r = np.swapaxes(xt, -1, -2) @ xt.conj()  # (..., B, K, K): Σ_s x_k conj(x_l)
    k = r.shape[-1]
    iu = np.triu_indices(k, 1)
    diag = np.diagonal(r, axis1=-2, axis2=-1).real
    up = r[..., iu[0], iu[1]]
    feats = np.concatenate([diag, up.real, up.imag], axis=-1).astype(np.float32)
    return feats.reshape(*feats.shape[:-2], -1)


class CsmBeamformer:
    """Delay-and-sum power for every grid direction from CSM features: ``power(feats) = feats @ U @ V``.

    Built once per steering and shared through :func:`narrowband_beamformer` / :func:`broadband_beamformer`
    (cached like the steering matrices); ``power`` takes NumPy (CPU) or
    torch (any device, factors copied there once) and returns the same type, shape (..., D).
    """

    def __init__(self, steering: np.ndarray, rtol: float = 1e-7) -> None:
        w = np.asarray(steering, dtype=np.complex128)
        if w.ndim == 2:
            w = w[None]
        if w.ndim != 3:
            raise ValueError(f"steering must be (D, K) or (B, D, K), got shape {w.shape}")
        self.n_bins, self.n_directions, self.n_elements = w.shape
        k = self.n_elements
        iu = np.triu_indices(k, 1)
        blocks = []
        for b in range(self.n_bins):  # one bin at a time: (K², D) never more than a few MB
            wb = w[b]
            cross = wb[:, iu[0]] * wb[:, iu[1]].conj()  # w_k conj(w_l), (D, pairs)
            blocks.append(
                np.concatenate([np.abs(wb) ** 2, 2 * cross.real, -2 * cross.imag], axis=1).T  # (K², D)
            )
        a = np.concatenate(blocks, axis=0)  # (B K², D)
        self.n_features = a.shape[0]
        self.u, self.v = _low_rank(a, rtol)
        self._torch: dict[str, tuple] = {}

    @property
    def rank(self) -> int:
        return 0 if self.u is None else self.u.shape[1]

    def flops_per_map(self) -> int:
        """Multiply-adds x 2 of one map (the figure the bench compares with the machine's GFLOP/s)."""
        if self.u is None:
            return 2 * self.n_features * self.n_directions
        return 2 * self.rank * (self.n_features + self.n_directions)

    def power(self, feats):
        if feats.shape[-1] != self.n_features:
            raise ValueError(
                f"CSM features must end in {self.n_features} = bins x elements² "
                f"({self.n_bins} x {self.n_elements}²), got shape {tuple(feats.shape)}"
            )
        if _is_torch(feats):
            u, v = self._torch_factors(feats.device)
            f = feats.to(v.dtype)
            return f @ v if u is None else (f @ u) @ v
        f = np.asarray(feats, dtype=np.float32)
        return f @ self.v if self.u is None else (f @ self.u) @ self.v

    def _torch_factors(self, device):
        import torch

        key = str(device)
        if key not in self._torch:
            u = None if self.u is None else torch.as_tensor(self.u, device=device)
            self._torch[key] = (u, torch.as_tensor(self.v, device=device))
        return self._torch[key]


def narrowband_beamformer(
    positions: np.ndarray, az_deg: np.ndarray, el_deg: np.ndarray, wavelength: float
) -> CsmBeamformer:
    """The CsmBeamformer of :func:`steering_matrix`'s weights; cached per geometry, grid and λ."""
    return _cached_beamformer(*_narrow_key(positions, az_deg, el_deg, wavelength))


def broadband_beamformer(
    positions: np.ndarray,
    az_deg: np.ndarray,
    el_deg: np.ndarray,
    freqs_hz: np.ndarray,
    speed: float = SPEED_OF_SOUND,
) -> CsmBeamformer:
    """The CsmBeamformer of :func:`broadband_steering`'s weights; cached per geometry, grid and band."""
    return _cached_beamformer(*_broad_key(positions, az_deg, el_deg, freqs_hz, speed))


@lru_cache(maxsize=32)
def _cached_beamformer(pos_k, az_k, el_k, params: tuple[float, ...], mode: str) -> CsmBeamformer:
    """Keyed like the steering cache (:func:`_cached`), whose weights it is built from."""
    return CsmBeamformer(_cached(pos_k, az_k, el_k, params, mode))


def db(power, floor_db: float):
    """10 log10(power) floored at ``floor_db``, float32; NumPy or torch."""
    if _is_torch(power):
        import torch

        values = 10.0 * torch.log10(torch.clamp(power, min=10.0 ** (floor_db / 10.0))).float()
        return torch.clamp(values, min=floor_db)
    return power_to_db(power, floor_db)


def _low_rank(a: np.ndarray, rtol: float) -> tuple[np.ndarray | None, np.ndarray]:
    """A ≈ U V (float32) when that is cheaper; randomized range finder, verified, else A itself."""
    q, d = a.shape
    budget = int(0.6 * q * d / (q + d))  # rank above which the factored product is not cheaper
    if budget < 8:
        return None, a.astype(np.float32)
    rng = np.random.default_rng(0)
    sketch = min(64, budget)
    while True:  # grow the sketch until its smallest singular value is below the tolerance
        y = a @ rng.standard_normal((d, sketch))
        y = a @ (a.T @ y)  # one power iteration sharpens the decay
        basis, _ = np.linalg.qr(y)
        uu, s, vt = np.linalg.svd(basis.T @ a, full_matrices=False)
        if s[-1] <= rtol * s[0] or sketch >= budget:
            break
        sketch = min(2 * sketch, budget)
    r = int((s > rtol * s[0]).sum())
    if r >= budget:
        return None, a.astype(np.float32)
    u = (basis @ uu[:, :r]) * s[:r]
    v = vt[:r]
    if np.abs(u @ v - a).max() > 10 * rtol * s[0]:  # the sketch missed part of the range
        return None, a.astype(np.float32)
    return u.astype(np.float32), v.astype(np.float32)


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def half_power_beamwidth(positions: np.ndarray, wavelength: float) -> float:
    """Full width (degrees) of the azimuth main lobe at boresight where the power is half the peak.

    Evaluated numerically on the actual array (uniform weights), so repeated or tapered virtual elements
    are accounted for; elevation 0.
    """
    az = np.linspace(-90.0, 90.0, 36001)
    p = beam_power(
        np.ones(len(_as_positions(positions)), np.complex64),
        steering_matrix(positions, az, [0.0], wavelength),
    )
    p = p / p.max()
    centre = len(az) // 2
    right = centre + int(np.argmax(p[centre:] < 0.5))
    left = centre - int(np.argmax(p[centre::-1] < 0.5))
    return float(az[right] - az[left])

"""FMCW chirp profile and the radar forward model: point scatterers (+ occluders) -> TDM-MIMO ADC frame.

ADC convention (TI style, IF = TX * conj(RX)): a scatterer on the path TX -> P -> RX of length d gives
    x[tx, rx, chirp, n] = a * exp(j 2π (f0 d / c + S d / c * n / fs)),
so range bin k of an N-point range FFT holds range k ΔR with ΔR = c fs / (2 S N) = c / (2 B), B = S N / fs
(the swept bandwidth while sampling). Amplitude follows the radar equation, a = sqrt(σ) / (R_tx R_rx), and
every wall of an occluder on the line of sight costs its material's one-way loss, twice (there and back).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from omnivla.sensors.beamforming import SPEED_OF_LIGHT

#: one-way loss per wall at 60 GHz, dB (cardboard, foam and cloth are nearly transparent; metal blocks)
MATERIAL_LOSS_DB: dict[str, float] = {
    "cardboard": 1.0,
    "foam": 0.3,
    "cloth": 0.5,
    "wood": 4.0,
    "metal": math.inf,
}


@dataclass(frozen=True)
class ChirpProfile:
    """One chirp: start frequency, slope, ADC rate and samples; ``n_chirps`` per TX in a frame."""

    start_freq_hz: float
    slope_hz_per_s: float
    sample_rate_hz: float
    n_samples: int
    n_chirps: int

    @property
    def bandwidth_hz(self) -> float:
        """Bandwidth swept while the ADC samples (what sets the range resolution)."""
        return self.slope_hz_per_s * self.n_samples / self.sample_rate_hz

    @property
    def range_resolution(self) -> float:
        return SPEED_OF_LIGHT / (2 * self.bandwidth_hz)

    @property
    def wavelength(self) -> float:
        """Wavelength at the centre of the sampled sweep, metres."""
        return SPEED_OF_LIGHT / (self.start_freq_hz + self.bandwidth_hz / 2)

    @property
    def ranges_m(self) -> np.ndarray:
        return np.arange(self.n_samples) * self.range_resolution


@dataclass(frozen=True)
class Occluder:
    """Axis-aligned box in the array frame (metres) made of ``material`` (a key of MATERIAL_LOSS_DB)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    material: str = "cardboard"

    def __post_init__(self) -> None:
        if self.material not in MATERIAL_LOSS_DB:
            raise ValueError(f"material: expected one of {sorted(MATERIAL_LOSS_DB)}, got {self.material!r}")

    def walls_crossed(self, points: np.ndarray) -> np.ndarray:
        """Walls the straight line from each point (N, 3) to the array origin crosses: 0, 1 or 2."""
        p = np.asarray(points, dtype=np.float64)
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        d = -p  # segment p + t d, t in [0, 1], ends at the origin
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - p) / d, (hi - p) / d
        t_near = np.where(d == 0, np.where((p >= lo) & (p <= hi), -np.inf, np.inf), np.minimum(t1, t2))
        t_far = np.where(d == 0, np.where((p >= lo) & (p <= hi), np.inf, -np.inf), np.maximum(t1, t2))
        enter, leave = t_near.max(axis=1), t_far.min(axis=1)
        hit = (enter <= leave) & (leave >= 0) & (enter <= 1)
        return np.where(inside, 1, np.where(hit & (enter > 0), 2, 0))

    def amplitude_factor(self, points: np.ndarray) -> np.ndarray:
        """Two-way amplitude transmission for each point."""
        loss = MATERIAL_LOSS_DB[self.material]
        walls = self.walls_crossed(points)
        if math.isinf(loss):
            return np.where(walls > 0, 0.0, 1.0)
        return 10.0 ** (-2 * walls * loss / 20.0)


def fmcw_frame(
    profile: ChirpProfile,
    tx_positions: np.ndarray,
    rx_positions: np.ndarray,
    points: np.ndarray,
    rcs_m2: np.ndarray,
    occluders: Sequence[Occluder] = (),
    snr_db: float | None = None,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Point scatterers (P, 3), array frame, RCS (P,) -> complex64 (n_tx, n_rx, n_chirps, n_samples).

    Noise is complex white Gaussian: ``snr_db`` sets it relative to the mean power of the noiseless ADC
    samples (per sample, before any processing gain); otherwise ``noise_std`` is its absolute std.
    """
    tx, rx = np.asarray(tx_positions, np.float64), np.asarray(rx_positions, np.float64)
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    rcs = np.broadcast_to(np.asarray(rcs_m2, np.float64), (len(pts),))
    if np.any(rcs < 0) or not np.isfinite(rcs).all():
        raise ValueError("rcs_m2: radar cross-sections must be finite and >= 0 (m²)")
    amp = np.sqrt(rcs)
    for occ in occluders:
        amp = amp * occ.amplitude_factor(pts)
    keep = amp > 0
    pts, amp = pts[keep], amp[keep]

    def dist(ant: np.ndarray) -> np.ndarray:  # (P, A): antennas lie in the array plane z = 0
        d = pts[:, None, :2] - ant[None, :, :]
        return np.sqrt((d**2).sum(-1) + pts[:, None, 2] ** 2)

    d_tx, d_rx = dist(tx), dist(rx)
    d = d_tx[:, :, None] + d_rx[:, None, :]  # (P, tx, rx)
    gain = amp[:, None, None] / (d_tx[:, :, None] * d_rx[:, None, :])
    t = np.arange(profile.n_samples) / profile.sample_rate_hz
    cycles = (profile.start_freq_hz * d / SPEED_OF_LIGHT)[..., None] + (
        profile.slope_hz_per_s * d / SPEED_OF_LIGHT
    )[..., None] * t
    chirp = np.einsum("ptr,ptrn->trn", gain, np.exp(2j * np.pi * (cycles % 1.0)))
    shape = (len(tx), len(rx), profile.n_chirps, profile.n_samples)
    frame = np.broadcast_to(chirp[:, :, None, :], shape)
    if snr_db is not None:
        power = float(np.mean(np.abs(chirp) ** 2))
        noise_std = math.sqrt(power / 10.0 ** (snr_db / 10.0)) if power > 0 else 0.0
    if noise_std > 0:
        rng = rng or np.random.default_rng()
        noise = rng.standard_normal((*shape, 2), dtype=np.float32) * np.float32(noise_std / math.sqrt(2))
        return (frame + (noise[..., 0] + 1j * noise[..., 1])).astype(np.complex64)
    return frame.astype(np.complex64)

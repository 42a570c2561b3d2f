"""Microphone-array forward model: point sources (position, waveform) -> mic signals.

Propagation is applied exactly in the frequency domain: each source's spectrum is multiplied by
exp(-j 2π f r_k / c) / r_k for mic k (fractional delays, 1/r spreading). The FFT is zero-padded past the
longest delay, so the delay is linear, not circular. Sensor noise is white Gaussian at ``snr_db`` relative
to the mean signal power over mics. Reverberation needs pyroomacoustics (optional extra ``bench``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from omnivla.sensors.beamforming import SPEED_OF_SOUND


def ringtone(
    tones_hz: Sequence[float],
    n_samples: int,
    sample_rate: int,
    burst_s: float = 0.4,
    gap_s: float = 0.2,
    ramp_s: float = 0.005,
) -> np.ndarray:
    """A multi-tone ringtone: equal-amplitude tones in bursts with raised-cosine edges, float64 (n,)."""
    t = np.arange(n_samples) / sample_rate
    tone = sum(np.sin(2 * np.pi * f * t + 0.7 * i) for i, f in enumerate(tones_hz)) / max(len(tones_hz), 1)
    phase = np.mod(t, burst_s + gap_s)
    ramp = np.clip(np.minimum(phase, burst_s - phase) / ramp_s, 0.0, 1.0)
    envelope = np.where(phase < burst_s, 0.5 - 0.5 * np.cos(np.pi * ramp), 0.0)
    return np.asarray(tone * envelope, dtype=np.float64)


def simulate_sources(
    mic_positions: np.ndarray,
    sources: Sequence[tuple[Sequence[float], np.ndarray]],
    sample_rate: int,
    n_samples: int,
    snr_db: float | None = None,
    speed: float = SPEED_OF_SOUND,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Sources [(xyz in the array frame, waveform emitted from t = 0)] -> float32 (n_samples, n_mics).

    The recording starts when the earliest sound reaches the nearest mic (a common offset), so the array
    sees the waveforms' beginnings; waveforms shorter than needed are zero after their end.
    """
    mics = np.hstack([np.asarray(mic_positions, np.float64), np.zeros((len(mic_positions), 1))])
    if not sources:
        raise ValueError("sources: need at least one (position, waveform) pair")
    dists = [np.linalg.norm(np.asarray(p, np.float64)[None, :] - mics, axis=1) for p, _ in sources]
    if any(np.any(d <= 0) for d in dists):
        raise ValueError("sources: a source sits on a microphone (distance 0)")
    start = min(float(d.min()) for d in dists) / speed
    longest = max(len(w) for _, w in sources)
    span = max(float(d.max()) for d in dists) / speed - start
    n_fft = 1 << math.ceil(math.log2(longest + n_samples + int(span * sample_rate) + 2))
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sample_rate)
    total = np.zeros((freqs.size, len(mics)), dtype=np.complex128)
    for (_, wave), r in zip(sources, dists, strict=True):
        spec = np.fft.rfft(np.asarray(wave, np.float64), n=n_fft)
        total += spec[:, None] * np.exp(-2j * np.pi * freqs[:, None] * (r[None, :] / speed - start)) / r[None]
    audio = np.fft.irfft(total, n=n_fft, axis=0)[:n_samples]
    if snr_db is not None:
        power = float(np.mean(audio**2))
        rng = rng or np.random.default_rng()
        audio = audio + rng.normal(
            0.0, math.sqrt(power / 10 ** (snr_db / 10)) if power > 0 else 0.0, audio.shape
        )
    return audio.astype(np.float32)


def simulate_room(
    mic_positions_world: np.ndarray,
    sources: Sequence[tuple[Sequence[float], np.ndarray]],
    sample_rate: int,
    n_samples: int,
    room_dim: Sequence[float],
    rt60_s: float,
) -> np.ndarray:
    """Reverberant room (image-source method, pyroomacoustics) -> float32 (n_samples, n_mics).

    Positions are in the room's frame (metres, inside ``room_dim``). Optional: raises ImportError naming the
    extra when pyroomacoustics is not installed.
    """
    try:
        import pyroomacoustics as pra
    except ImportError:
        raise ImportError("reverberation needs pyroomacoustics: pip install 'omnivla[bench]'") from None
    absorption, max_order = pra.inverse_sabine(rt60_s, room_dim)
    room = pra.ShoeBox(room_dim, fs=sample_rate, materials=pra.Material(absorption), max_order=max_order)
    for pos, wave in sources:
        room.add_source(list(pos), signal=np.asarray(wave, np.float64))
    room.add_microphone_array(np.asarray(mic_positions_world, np.float64).T)
    room.simulate()
    sig = room.mic_array.signals.T
    out = np.zeros((n_samples, sig.shape[1]), dtype=np.float32)
    out[: min(n_samples, len(sig))] = sig[:n_samples]
    return out

"""Microphone array (ReSpeaker-like 6-mic circle): audio -> STFT -> broadband SRP az/el heatmap in dB.

The steered-response power sums |w_b^H x_{f,b}|² over the STFT bins of the band [f_min_hz, f_max_hz] and over
frames: the broadband form of eq. 1, with Φ_k = 2π f p_k·u / c per bin.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap, SensorPlugin
from omnivla.sensors.beamforming import broadband_steering, power_to_db, srp_power
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import FixedColormap
from omnivla.sim.scene import Scene, world_to_array

#: calibration of the synthetic rig (omnivla.sim.scene.angular_calibration of the default mount and grid)
DEFAULT_CALIBRATION = {"rotation_deg": 0.0, "crop": [0.063, 0.1776, 0.8376, 0.8912]}


@SENSORS.register("acoustic")
class MicArray(SensorPlugin):
    """Circular microphone array; mic k sits at angle 2πk/n_mics on the circle (raw column k).

    ``noise_std`` and ``mount_xyz`` only feed ``simulate``.
    """

    unit = "dB"

    def __init__(
        self,
        n_mics: int = 6,
        radius_m: float = 0.0463,
        sample_rate: int = 16000,
        n_samples: int = 1024,
        n_fft: int = 512,
        hop: int = 256,
        f_min_hz: float = 500.0,
        f_max_hz: float = 4000.0,
        speed_of_sound: float = 343.0,
        az_min_deg: float = -40.0,
        az_max_deg: float = 40.0,
        n_az: int = 32,
        el_min_deg: float = -40.0,
        el_max_deg: float = 40.0,
        n_el: int = 16,
        floor_db: float = -120.0,
        noise_std: float = 0.02,
        mount_xyz: Sequence[float] = (0.04, 0.03, 0.55),
        vmin: float = -4.0,
        vmax: float = 6.0,
        colormap: str = "turbo",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
    ) -> None:
        if int(n_mics) < 2:
            raise ValueError(f"n_mics must be >= 2, got {n_mics}")
        if not 0 < f_min_hz < f_max_hz <= sample_rate / 2:
            raise ValueError(
                f"f_min_hz/f_max_hz: need 0 < f_min_hz < f_max_hz <= sample_rate/2, "
                f"got {f_min_hz}, {f_max_hz}"
            )
        if int(hop) < 1 or int(n_fft) < 2:
            raise ValueError(f"n_fft must be >= 2 and hop >= 1, got n_fft={n_fft}, hop={hop}")
        self.n_mics, self.radius_m = int(n_mics), float(radius_m)
        self.sample_rate = int(sample_rate)
        self.n_samples, self.n_fft, self.hop = int(n_samples), int(n_fft), int(hop)
        self.speed_of_sound = float(speed_of_sound)
        self.azimuth_deg = np.linspace(float(az_min_deg), float(az_max_deg), int(n_az))
        self.elevation_deg = np.linspace(float(el_min_deg), float(el_max_deg), int(n_el))
        self.floor_db = float(floor_db)
        self.noise_std = float(noise_std)
        self.mount_xyz = tuple(float(v) for v in mount_xyz)
        self.cmap = FixedColormap(float(vmin), float(vmax), colormap, tuple(nan_color))
        self.calibration = load_calibration(calibration, "acoustic")

        angles = 2 * np.pi * np.arange(self.n_mics) / self.n_mics
        #: (n_mics, 2) metres, one row per raw column
        self.element_positions = self.radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        freqs = np.fft.rfftfreq(self.n_fft, 1.0 / self.sample_rate)
        self._bins = np.flatnonzero((freqs >= f_min_hz) & (freqs <= f_max_hz))
        self.band_hz = freqs[self._bins]
        self._window = np.hanning(self.n_fft).astype(np.float32)
        self._window_gain = float(self._window.sum())
        self._steering = broadband_steering(
            self.element_positions, self.azimuth_deg, self.elevation_deg, self.band_hz, self.speed_of_sound
        )

    def raw_spec(self) -> RawSpec:
        return RawSpec((self.n_samples, self.n_mics))

    def preprocess(self, raw: np.ndarray) -> SensorMap:
        """All-zero audio gives a flat map at ``floor_db`` with flag "silent"; NaN/Inf samples become 0."""
        x = np.asarray(raw, dtype=np.float32)
        if x.ndim != 2:
            raise ValueError(f"raw: audio must be 2-D (n_samples, n_mics), got shape {x.shape}")
        if x.shape[1] != self.n_mics:
            raise ValueError(
                f"n_mics: audio has {x.shape[1]} channels (columns), expected n_mics = {self.n_mics} "
                f"(shape (n_samples, n_mics))"
            )
        if x.shape[0] < self.n_fft:
            raise ValueError(
                f"n_samples: audio has {x.shape[0]} samples, expected at least n_fft = {self.n_fft} "
                f"(one FFT window)"
            )
        flags: set[str] = set()
        finite = np.isfinite(x)
        if not finite.all():
            x = np.where(finite, x, 0.0).astype(np.float32)
            flags.add("nonfinite")
        shape = (len(self.elevation_deg), len(self.azimuth_deg))
        if not np.any(x):
            flags.add("silent")
            return self._map(np.full(shape, self.floor_db, dtype=np.float32), flags)
        n_frames = 1 + (x.shape[0] - self.n_fft) // self.hop
        idx = np.arange(self.n_fft)[None, :] + self.hop * np.arange(n_frames)[:, None]
        frames = x[idx] * self._window[None, :, None]  # (F, n_fft, K)
        spec = np.fft.rfft(frames, axis=1)[:, self._bins, :] / self._window_gain  # (F, B, K)
        power = srp_power(spec.astype(np.complex64), self._steering) / (n_frames * self.n_mics**2)
        return self._map(power_to_db(power, self.floor_db).reshape(shape), flags)

    def _map(self, values: np.ndarray, flags: set[str]) -> SensorMap:
        return SensorMap(
            values, "dB", "angular", self.azimuth_deg.copy(), self.elevation_deg.copy(), frozenset(flags)
        )

    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
        """Angular map shown with elevation up (row 0 = highest elevation), then rotate + crop + resize."""
        return self.calibration.apply(sensor_map.values[::-1], image_hw)

    def colormap(self, aligned: np.ndarray) -> np.ndarray:
        return self.cmap(aligned)

    def simulate(self, scene: Scene) -> np.ndarray:
        """Sounding objects (multi-tone) -> mic signals with exact delays applied in the frequency domain.

        Each tone is snapped to an FFT bin of the frame, so the frame is exactly periodic and the circular
        frequency-domain delay exp(-j 2π f r_k / c) is exact; amplitude falls as 1/r_k; seeded white noise.
        """
        n = self.n_samples
        freqs = np.fft.rfftfreq(n, 1.0 / self.sample_rate)
        total = np.zeros((self.n_mics, freqs.size), dtype=np.complex128)
        mics = np.hstack([self.element_positions, np.zeros((self.n_mics, 1))])
        for obj in scene.objects:
            if obj.sound_amplitude <= 0 or not obj.tones_hz:
                continue
            src = world_to_array(np.array([[obj.x, obj.y, obj.z_top]]), self.mount_xyz)[0]
            r = np.linalg.norm(src[None, :] - mics, axis=1)  # (K,)
            spec = np.zeros(freqs.size, dtype=np.complex128)
            phases = obj.tone_phases or (0.0,) * len(obj.tones_hz)
            for f, ph in zip(obj.tones_hz, phases, strict=False):
                b = int(round(f * n / self.sample_rate))
                if 0 < b < freqs.size - 1:
                    spec[b] += obj.sound_amplitude * n / 2 * np.exp(1j * ph)
            total += (
                spec[None, :]
                * np.exp(-2j * np.pi * freqs[None, :] * r[:, None] / self.speed_of_sound)
                / r[:, None]
            )
        audio = np.fft.irfft(total, n=n, axis=1).T  # (n, K)
        rng = np.random.default_rng([scene.noise_seed, zlib.crc32(b"acoustic")])
        audio = audio + rng.normal(0.0, self.noise_std, audio.shape)
        return audio.astype(np.float32)

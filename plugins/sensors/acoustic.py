"""Microphone array (ReSpeaker 6-mic circle): audio -> STFT -> broadband SRP az/el heatmap in dB.

The steered-response power sums |w_b^H x_{f,b}|² over the STFT bins of the band [f_min_hz, f_max_hz] and over
frames: the broadband form of eq. 1, with Φ_k = 2π f p_k·u / c per bin. It is computed from the per-bin
cross-spectral matrices (omnivla.sensors.beamforming.CsmBeamformer), batched over frames; ``phat`` whitens
each spectrum first (SRP-PHAT). Geometry: a circle (``n_mics``, ``radius_m``; the synthetic rig), or
``geometry: respeaker6 | <path.yaml>`` (omnivla/sensors/boards/), or explicit ``mic_positions`` (metres).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap
from omnivla.sensors.beamforming import (
    broadband_beamformer,
    csm_features,
    db,
    half_power_beamwidth,
    rescaled_if_overflowed,
)
from omnivla.sensors.boards import SYNTHETIC_GRID, grid_extent, layered, load_board, positions_m
from omnivla.sensors.calibrated import CalibratedSensor, default_calibration_problem
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import make_colormap
from omnivla.sensors.scene import Scene, world_to_array

#: calibration of the synthetic rig (omnivla.sim.scene.angular_calibration of the default mount and grid)
DEFAULT_CALIBRATION = {"rotation_deg": 0.0, "crop": [0.063, 0.1776, 0.8376, 0.8912]}


#: the synthetic rig's array (ReSpeaker-like circle, 32 x 16 grid over +-40 deg); a ``geometry`` board file,
#: then explicit arguments, override it
_ARRAY = {
    "n_mics": 6,
    "radius_m": 0.0463,
    "sample_rate": 16000,
    **SYNTHETIC_GRID,
}


@SENSORS.register("acoustic")
class MicArray(CalibratedSensor):
    """Circular microphone array; mic k sits at angle 2πk/n_mics on the circle (raw column k).

    ``noise_std`` and ``mount_xyz`` only feed ``simulate``.
    """

    unit = "dB"

    def __init__(
        self,
        geometry: str | Path | None = None,
        mic_positions: Sequence[Sequence[float]] | None = None,
        phat: bool = False,
        n_mics: int | None = None,
        radius_m: float | None = None,
        sample_rate: int | None = None,
        n_samples: int = 1024,
        n_fft: int = 512,
        hop: int = 256,
        f_min_hz: float = 500.0,
        f_max_hz: float = 4000.0,
        speed_of_sound: float = 343.0,
        az_min_deg: float | None = None,
        az_max_deg: float | None = None,
        n_az: int | None = None,
        el_min_deg: float | None = None,
        el_max_deg: float | None = None,
        n_el: int | None = None,
        floor_db: float = -120.0,
        noise_std: float = 0.02,
        mount_xyz: Sequence[float] = (0.04, 0.03, 0.55),
        vmin: float = -4.0,
        vmax: float = 6.0,
        dynamic_range_db: float | None = None,
        reference_db: float | str = "peak",
        colormap: str = "turbo",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
    ) -> None:
        board = load_board(geometry, "microphones") if geometry is not None else {}
        self.geometry = None if geometry is None else str(geometry)
        given = {"n_mics": n_mics, "radius_m": radius_m, "sample_rate": sample_rate}
        given |= {"az_min_deg": az_min_deg, "az_max_deg": az_max_deg, "n_az": n_az}
        given |= {"el_min_deg": el_min_deg, "el_max_deg": el_max_deg, "n_el": n_el}
        p = layered(given, board, _ARRAY)
        n_mics, radius_m, sample_rate = p["n_mics"], p["radius_m"], int(p["sample_rate"])
        az_min_deg, az_max_deg, n_az = p["az_min_deg"], p["az_max_deg"], p["n_az"]
        el_min_deg, el_max_deg, n_el = p["el_min_deg"], p["el_max_deg"], p["n_el"]
        if mic_positions is None and "mic_positions" in board:
            mic_positions = positions_m(
                board["mic_positions"], board.get("positions_unit", "m"), None, "mic_positions"
            )
        if mic_positions is not None:
            positions = positions_m(mic_positions, "m", None, "mic_positions")
            n_mics = len(positions)
        if int(n_mics) < 2:
            raise ValueError(f"n_mics must be >= 2, got {n_mics}")
        if int(n_az) < 1 or int(n_el) < 1:
            raise ValueError(f"n_az and n_el must be >= 1, got n_az={n_az}, n_el={n_el}")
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
        self.phat = bool(phat)
        self.cmap = make_colormap(vmin, vmax, colormap, nan_color, dynamic_range_db, reference_db)
        self.calibration = load_calibration(calibration, "acoustic")
        self.calibration_problem = default_calibration_problem(
            "acoustic", calibration, DEFAULT_CALIBRATION, grid_extent(p), grid_extent(SYNTHETIC_GRID)
        )

        if mic_positions is None:
            angles = 2 * np.pi * np.arange(self.n_mics) / self.n_mics
            positions = self.radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        #: (n_mics, 2) metres, one row per raw column
        self.element_positions = positions
        freqs = np.fft.rfftfreq(self.n_fft, 1.0 / self.sample_rate)
        self._bins = np.flatnonzero((freqs >= f_min_hz) & (freqs <= f_max_hz))
        self.band_hz = freqs[self._bins]
        self._window = np.hanning(self.n_fft).astype(np.float32)
        self._window_gain = float(self._window.sum())
        if self._bins.size == 0:
            raise ValueError(
                f"f_min_hz/f_max_hz: no STFT bin of n_fft = {self.n_fft} at {self.sample_rate} Hz lies in "
                f"[{f_min_hz}, {f_max_hz}] Hz"
            )
        self._bf = broadband_beamformer(
            self.element_positions, self.azimuth_deg, self.elevation_deg, self.band_hz, self.speed_of_sound
        )
        self._torch: dict[str, Any] = {}

    @property
    def beamwidth_deg(self) -> float:
        """Half-power azimuth beamwidth at boresight at the band's top frequency (the narrowest beam)."""
        return half_power_beamwidth(self.element_positions, self.speed_of_sound / float(self.band_hz[-1]))

    def raw_spec(self) -> RawSpec:
        return RawSpec((self.n_samples, self.n_mics))

    def preprocess(self, raw: np.ndarray, sample_rate: int | None = None) -> SensorMap:
        """All-zero audio gives a flat map at ``floor_db`` with flag "silent"; NaN/Inf samples become 0
        (flag "nonfinite"); samples so large that float32 powers overflow are rescaled (flag "rescaled").

        ``sample_rate`` (optional) is checked against the array's: a mismatch is an error, not a silent
        misdirection (delays scale with it).
        """
        x = self._check(raw, sample_rate, batched=False)
        flags: set[str] = set()
        finite = np.isfinite(x)
        if not finite.all():
            x = np.where(finite, x, 0.0).astype(np.float32)
            flags.add("nonfinite")
        shape = (len(self.elevation_deg), len(self.azimuth_deg))
        if not np.any(x):
            flags.add("silent")
            return self._map(np.full(shape, self.floor_db, dtype=np.float32), flags)
        values = self._maps_numpy(x[None])[0]
        values = rescaled_if_overflowed(values, x, lambda y: self._maps_numpy(y[None])[0], flags)
        return self._map(values, flags)

    def maps(self, audio, backend: str = "numpy"):
        """Batched maps in dB, (N, n_el, n_az), from (N, n_samples, n_mics) finite audio (no fallbacks).

        ``backend="torch"`` takes a torch tensor (any device) and returns one; NumPy agrees within 0.01 dB.
        """
        if backend == "torch":
            return self._maps_torch(audio)
        return self._maps_numpy(self._check(audio, None, batched=True))

    def _maps_numpy(self, x: np.ndarray) -> np.ndarray:
        """:meth:`maps` of already checked float32 audio (N, n_samples, n_mics)."""
        n_frames = 1 + (x.shape[1] - self.n_fft) // self.hop
        idx = np.arange(self.n_fft)[None, :] + self.hop * np.arange(n_frames)[:, None]
        frames = x[:, idx] * self._window[None, None, :, None]  # (N, F, n_fft, K)
        spec = np.fft.rfft(frames, axis=2)[:, :, self._bins, :]  # (N, F, B, K)
        spec = (spec / self._window_gain).astype(np.complex64)
        power = self._bf.power(csm_features(spec, self.phat)) / np.float32(n_frames * self.n_mics**2)
        return db(power, self.floor_db).reshape(len(x), len(self.elevation_deg), len(self.azimuth_deg))

    def _maps_torch(self, audio):
        import torch

        x = audio.to(torch.float32)
        key = str(x.device)
        if key not in self._torch:
            self._torch[key] = (
                torch.as_tensor(self._window, device=x.device),
                torch.as_tensor(self._bins, device=x.device),
            )
        window, bins = self._torch[key]
        frames = x.unfold(1, self.n_fft, self.hop)  # (N, F, K, n_fft)
        spec = torch.fft.rfft(frames * window, dim=-1)[..., bins] / self._window_gain  # (N, F, K, B)
        spec = spec.transpose(-1, -2)  # (N, F, B, K)
        power = self._bf.power(csm_features(spec, self.phat)) / (spec.shape[1] * self.n_mics**2)
        return db(power, self.floor_db).reshape(len(x), len(self.elevation_deg), len(self.azimuth_deg))

    def _check(self, raw: np.ndarray, sample_rate: int | None, batched: bool) -> np.ndarray:
        if sample_rate is not None and int(sample_rate) != self.sample_rate:
            raise ValueError(
                f"sample_rate: audio is at {sample_rate} Hz, expected sample_rate = {self.sample_rate} Hz "
                "(resample first or configure the sensor)"
            )
        x = np.asarray(raw, dtype=np.float32)
        if x.ndim != 2 + batched:
            want = "(N, n_samples, n_mics)" if batched else "(n_samples, n_mics)"
            raise ValueError(f"raw: audio must be {2 + batched}-D {want}, got shape {x.shape}")
        if x.shape[-1] != self.n_mics:
            raise ValueError(
                f"n_mics: audio has {x.shape[-1]} channels (columns), expected n_mics = {self.n_mics} "
                f"(shape (n_samples, n_mics))"
            )
        if x.shape[-2] < self.n_fft:
            raise ValueError(
                f"n_samples: audio has {x.shape[-2]} samples, expected at least n_fft = {self.n_fft} "
                f"(one FFT window)"
            )
        return x

    def _map(self, values: np.ndarray, flags: set[str]) -> SensorMap:
        return SensorMap(
            values, "dB", "angular", self.azimuth_deg.copy(), self.elevation_deg.copy(), frozenset(flags)
        )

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

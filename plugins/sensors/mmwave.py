"""TDM-MIMO FMCW mmWave radar: ADC frame -> range FFT -> range gate -> eq. 1 az/el heatmap in dB.

ADC convention (TI style, IF = TX * conj(RX)): a point at round-trip distance d gives the sample
    x[tx, rx, chirp, n] = a * exp(j 2π (f0 d / c + (d / 2) / ΔR * n / N)),    ΔR = c / (2 B),
so range bin k holds range k ΔR and the phase grows with distance. Eq. 1 expects the element phase to grow
towards the source (exp(+jΦ_k)), so the range-FFT snapshots are conjugated before beamforming.

Board: n_rx receivers along x and n_tx transmitters along y, all λ/2 apart, so the virtual array
(tx + rx) is an n_rx x n_tx planar λ/2 grid that resolves azimuth and elevation (default 3 TX x 4 RX, 12
virtual elements like an IWR6843AOP-class board; 2 TX would leave elevation nearly unresolved).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap, SensorPlugin
from omnivla.sensors.beamforming import SPEED_OF_LIGHT, power_to_db, steering_matrix, summed_beam_power
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import FixedColormap
from omnivla.sim.scene import Scene, world_to_array

#: calibration of the synthetic rig (omnivla.sim.scene.angular_calibration of the default mount and grid)
DEFAULT_CALIBRATION = {"rotation_deg": 0.0, "crop": [0.1899, 0.1376, 0.902, 0.7983]}


@SENSORS.register("mmwave")
class MmWaveRadar(SensorPlugin):
    """FMCW radar heatmap. ``clutter_removal`` subtracts the mean over chirps (static clutter).

    Clutter removal is OFF by default: the synthetic scenes are static, so subtracting the chirp mean would
    remove every return (the hidden object included). Turn it on for real recordings with a static scene
    background and moving targets of interest. ``noise_std`` and ``mount_xyz`` only feed ``simulate``.
    """

    unit = "dB"

    def __init__(
        self,
        n_tx: int = 3,
        n_rx: int = 4,
        n_chirps: int = 16,
        n_samples: int = 64,
        start_freq_ghz: float = 60.0,
        bandwidth_ghz: float = 4.0,
        min_range_m: float = 0.25,
        max_range_m: float = 1.0,
        clutter_removal: bool = False,
        az_min_deg: float = -40.0,
        az_max_deg: float = 40.0,
        n_az: int = 32,
        el_min_deg: float = -40.0,
        el_max_deg: float = 40.0,
        n_el: int = 16,
        floor_db: float = -120.0,
        noise_std: float = 0.05,
        mount_xyz: Sequence[float] = (-0.04, -0.03, 0.60),
        vmin: float = -15.0,
        vmax: float = 15.0,
        colormap: str = "jet",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
    ) -> None:
        for name, v in (("n_tx", n_tx), ("n_rx", n_rx), ("n_chirps", n_chirps), ("n_samples", n_samples)):
            if int(v) < 1:
                raise ValueError(f"{name} must be >= 1, got {v}")
        self.n_tx, self.n_rx, self.n_chirps, self.n_samples = (
            int(n_tx),
            int(n_rx),
            int(n_chirps),
            int(n_samples),
        )
        self.start_freq_hz = float(start_freq_ghz) * 1e9
        self.bandwidth_hz = float(bandwidth_ghz) * 1e9
        self.range_resolution = SPEED_OF_LIGHT / (2 * self.bandwidth_hz)
        self.min_range_m, self.max_range_m = float(min_range_m), float(max_range_m)
        self.clutter_removal = bool(clutter_removal)
        self.azimuth_deg = np.linspace(float(az_min_deg), float(az_max_deg), int(n_az))
        self.elevation_deg = np.linspace(float(el_min_deg), float(el_max_deg), int(n_el))
        self.floor_db = float(floor_db)
        self.noise_std = float(noise_std)
        self.mount_xyz = tuple(float(v) for v in mount_xyz)
        self.cmap = FixedColormap(float(vmin), float(vmax), colormap, tuple(nan_color))
        self.calibration = load_calibration(calibration, "mmwave")

        half = self.wavelength / 2
        self.rx_positions = np.stack(
            [(np.arange(self.n_rx) - (self.n_rx - 1) / 2) * half, np.zeros(self.n_rx)], 1
        )
        self.tx_positions = np.stack(
            [np.zeros(self.n_tx), (np.arange(self.n_tx) - (self.n_tx - 1) / 2) * half], 1
        )
        #: virtual array (K = n_tx * n_rx, 2), tx-major: row m * n_rx + n is TX m with RX n
        self.element_positions = (self.tx_positions[:, None, :] + self.rx_positions[None, :, :]).reshape(
            -1, 2
        )
        ranges = np.arange(self.n_samples) * self.range_resolution
        self.range_bins = np.flatnonzero((ranges >= self.min_range_m) & (ranges <= self.max_range_m))
        if self.range_bins.size == 0:
            raise ValueError(
                f"max_range_m/min_range_m: no range bin in [{self.min_range_m}, {self.max_range_m}] m "
                f"(bins are {self.range_resolution:.4f} m, up to {ranges[-1]:.3f} m)"
            )
        self._window = np.hanning(self.n_samples).astype(np.float32)
        self._window_gain = float(self._window.sum())
        self._steering = steering_matrix(
            self.element_positions, self.azimuth_deg, self.elevation_deg, self.wavelength
        )

    @property
    def wavelength(self) -> float:
        """Wavelength at the chirp's centre frequency, metres."""
        return SPEED_OF_LIGHT / (self.start_freq_hz + self.bandwidth_hz / 2)

    @property
    def raw_shape(self) -> tuple[int, int, int, int]:
        return (self.n_tx, self.n_rx, self.n_chirps, self.n_samples)

    def raw_spec(self) -> RawSpec:
        return RawSpec((*self.raw_shape, 2))

    def to_storage(self, raw: np.ndarray) -> np.ndarray:
        """complex (n_tx, n_rx, n_chirps, n_samples) -> float32 (..., 2) as (real, imag)."""
        z = np.asarray(raw)
        return np.stack([z.real, z.imag], axis=-1).astype(np.float32)

    def from_storage(self, stored: np.ndarray) -> np.ndarray:
        s = np.asarray(stored, dtype=np.float32)
        if s.shape[-1:] != (2,):
            raise ValueError(
                f"stored mmwave frame needs a trailing (real, imag) axis of 2, got shape {s.shape}"
            )
        return (s[..., 0] + 1j * s[..., 1]).astype(np.complex64)

    def preprocess(self, raw: np.ndarray) -> SensorMap:
        x = np.asarray(raw)
        if not np.iscomplexobj(x):
            raise ValueError(
                f"raw: mmwave ADC frame must be complex (n_tx, n_rx, n_chirps, n_samples) = "
                f"{self.raw_shape}, got real dtype {x.dtype} with shape {x.shape}; "
                "stored frames go through from_storage() first"
            )
        if x.shape != self.raw_shape:
            raise ValueError(
                f"raw: mmwave ADC frame shape must be (n_tx, n_rx, n_chirps, n_samples) = {self.raw_shape}, "
                f"got {x.shape}"
            )
        flags: set[str] = set()
        finite = np.isfinite(x)
        if not finite.all():
            x = np.where(finite, x, 0)
            flags.add("nonfinite")
        x = x.astype(np.complex64)
        if not np.any(x):
            flags.add("silent")
        if self.clutter_removal:
            x = x - x.mean(axis=2, keepdims=True)
        spec = self._range_fft(x)[..., self.range_bins]
        k = self.n_tx * self.n_rx
        snapshots = np.conj(spec.reshape(k, -1).T)  # (chirps * gated bins, K)
        # sum over gated range bins, mean over chirps
        power = summed_beam_power(snapshots, self._steering) / (self.n_chirps * k**2)
        values = power_to_db(power, self.floor_db).reshape(len(self.elevation_deg), len(self.azimuth_deg))
        return SensorMap(
            values, "dB", "angular", self.azimuth_deg.copy(), self.elevation_deg.copy(), frozenset(flags)
        )

    def range_profile(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ranges_m, power) over all range bins, power summed over elements and averaged over chirps."""
        spec = self._range_fft(np.asarray(raw, dtype=np.complex64))
        power = (np.abs(spec) ** 2).sum(axis=(0, 1)).mean(axis=0)
        return np.arange(self.n_samples) * self.range_resolution, power

    def _range_fft(self, x: np.ndarray) -> np.ndarray:
        """Hann-windowed FFT over fast time, scaled so a unit-amplitude return peaks at 1."""
        return np.fft.fft(x * self._window, axis=-1) / self._window_gain

    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
        """Angular map shown with elevation up (row 0 = highest elevation), then rotate + crop + resize."""
        return self.calibration.apply(sensor_map.values[::-1], image_hw)

    def colormap(self, aligned: np.ndarray) -> np.ndarray:
        return self.cmap(aligned)

    def simulate(self, scene: Scene) -> np.ndarray:
        """Point scatterers -> ADC frame: exact two-way TX/RX path per antenna pair, 1/R² amplitude, noise."""
        pts, amps = [], []
        for obj in scene.objects:
            if obj.radar_amplitude > 0:
                p = obj.radar_points()
                pts.append(p)
                amps.append(np.full(len(p), obj.radar_amplitude / len(p) ** 0.5))
        shape = self.raw_shape
        frame = np.zeros((self.n_tx, self.n_rx, self.n_samples), dtype=np.complex128)
        if pts:
            a = world_to_array(np.concatenate(pts), self.mount_xyz)  # (P, 3), array frame
            amp = np.concatenate(amps)

            def dist(ant: np.ndarray) -> np.ndarray:  # (P, A): antennas lie in the array plane z = 0
                d = a[:, None, :2] - ant[None, :, :]
                return np.sqrt((d**2).sum(-1) + a[:, None, 2] ** 2)

            d = dist(self.tx_positions)[:, :, None] + dist(self.rx_positions)[:, None, :]  # (P, tx, rx)
            n = np.arange(self.n_samples) / self.n_samples
            phase = self.start_freq_hz * d / SPEED_OF_LIGHT
            beat = (d / 2 / self.range_resolution)[..., None] * n  # cycles up to sample n
            gain = amp / (d.mean(axis=(1, 2)) / 2) ** 2
            frame = np.einsum("p,ptrn->trn", gain, np.exp(2j * np.pi * (phase[..., None] + beat)))
        rng = np.random.default_rng([scene.noise_seed, zlib.crc32(b"mmwave")])
        noise = rng.standard_normal((*shape, 2), dtype=np.float32) * (self.noise_std / np.sqrt(2))
        out = np.broadcast_to(frame[:, :, None, :], shape) + (noise[..., 0] + 1j * noise[..., 1])
        return out.astype(np.complex64)

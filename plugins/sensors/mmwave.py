"""TDM-MIMO FMCW mmWave radar: ADC frame -> range FFT -> clutter removal -> range gate -> eq. 1 -> dB.

Pipeline per frame (complex64 (n_tx, n_rx, n_chirps, n_samples), TI convention, see omnivla.sensors.fmcw):
Hann-windowed range FFT, evaluated only at the gated bins (a (n_samples, n_gated) DFT matrix: cheaper than a
full FFT when the gate keeps a tabletop's few bins); optional static clutter removal (mean over chirps);
delay-and-sum over the az/el grid (eq. 1) in the cross-spectral-matrix form w^H R w; gated range bins
combined by power sum (``combine: sum``) or max (``combine: max``); dB. Per-range-bin maps and the range of
the strongest return per direction come from ``range_maps`` and ``range_of_peak``. Eq. 1 expects the element
phase to grow towards the source (exp(+jΦ_k)); the TI IF phase grows with distance, so snapshots are
conjugated before beamforming.

Geometry: the synthetic rig's default is n_rx receivers along x and n_tx transmitters along y, λ/2 apart (a
planar virtual array). ``board: iwr6843isk | iwr6843aop | <path.yaml>`` loads real geometry and the chirp
profile (omnivla/sensors/boards/); ``chirp_cfg: <path.cfg>`` takes the chirp profile from the TI mmWave SDK
``.cfg`` the radar runs (the same file configures the radar and the beamformer); explicit arguments override
both.
"""

from __future__ import annotations

import logging
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnivla.paths import user_path
from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap
from omnivla.sensors.beamforming import (
    csm_features,
    db,
    half_power_beamwidth,
    narrowband_beamformer,
    rescaled_if_overflowed,
)
from omnivla.sensors.boards import SYNTHETIC_GRID, grid_extent, layered, load_board, positions_m
from omnivla.sensors.calibrated import CalibratedSensor, default_calibration_problem
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import make_colormap
from omnivla.sensors.fmcw import ChirpProfile, Occluder, fmcw_frame
from omnivla.sensors.scene import Scene, world_to_array
from omnivla.sensors.ti_cfg import load_cfg

log = logging.getLogger(__name__)

#: calibration of the synthetic rig (omnivla.sim.scene.angular_calibration of the default mount and grid)
DEFAULT_CALIBRATION = {"rotation_deg": 0.0, "crop": [0.1899, 0.1376, 0.902, 0.7983]}

#: synthetic-rig defaults of the parameters a board may set
_RIG = {
    "n_tx": 3,
    "n_rx": 4,
    "n_chirps": 16,
    "n_samples": 64,
    "start_freq_ghz": 60.0,
    "bandwidth_ghz": 4.0,
    "slope_mhz_per_us": None,
    "sample_rate_msps": None,
    "tx_positions": None,
    "rx_positions": None,
    "positions_unit": "m",
    **SYNTHETIC_GRID,
}


def _warn_if_sweep_changed(board, board_fields: dict, given: dict) -> None:
    """A board's chirp is a slope and a sample rate: fewer samples than the board's sweep less bandwidth."""
    n = given.get("n_samples")
    if board is None or n is None or "n_samples" not in board_fields:
        return
    slope = given.get("slope_mhz_per_us") or board_fields.get("slope_mhz_per_us")
    fs = given.get("sample_rate_msps") or board_fields.get("sample_rate_msps")
    if slope and fs and int(n) != int(board_fields["n_samples"]) and given.get("bandwidth_ghz") is None:
        log.warning(
            "mmwave: n_samples=%d with board '%s' (%d samples) sweeps %.2f GHz instead of the board's "
            "%.2f GHz (same slope and sample rate); set n_samples: null to keep the board's chirp",
            int(n),
            board,
            int(board_fields["n_samples"]),
            float(slope) * int(n) / float(fs) / 1e3,
            float(slope) * int(board_fields["n_samples"]) / float(fs) / 1e3,
        )


@SENSORS.register("mmwave")
class MmWaveRadar(CalibratedSensor):
    """FMCW radar heatmap. ``clutter_removal`` subtracts the mean over chirps (static clutter).

    Clutter removal is OFF by default: the synthetic scenes are static, so subtracting the chirp mean would
    remove every return (the hidden object included). Turn it on for real recordings with a static scene
    background and moving targets of interest. ``noise_std`` / ``snr_db`` and ``mount_xyz`` only feed
    ``simulate``. Without ``slope_mhz_per_us`` and ``sample_rate_msps`` the chirp sweeps ``bandwidth_ghz``
    over the ``n_samples`` samples (the ADC rate then does not matter: only the swept bandwidth does).
    """

    unit = "dB"

    def __init__(
        self,
        board: str | Path | None = None,
        n_tx: int | None = None,
        n_rx: int | None = None,
        n_chirps: int | None = None,
        n_samples: int | None = None,
        start_freq_ghz: float | None = None,
        bandwidth_ghz: float | None = None,
        slope_mhz_per_us: float | None = None,
        sample_rate_msps: float | None = None,
        tx_positions: Sequence[Sequence[float]] | None = None,
        rx_positions: Sequence[Sequence[float]] | None = None,
        positions_unit: str | None = None,
        min_range_m: float = 0.25,
        max_range_m: float = 1.0,
        clutter_removal: bool = False,
        combine: str = "sum",
        az_min_deg: float | None = None,
        az_max_deg: float | None = None,
        n_az: int | None = None,
        el_min_deg: float | None = None,
        el_max_deg: float | None = None,
        n_el: int | None = None,
        floor_db: float = -120.0,
        noise_std: float = 0.05,
        snr_db: float | None = None,
        mount_xyz: Sequence[float] = (-0.04, -0.03, 0.60),
        vmin: float = -15.0,
        vmax: float = 15.0,
        dynamic_range_db: float | None = None,
        reference_db: float | str = "peak",
        colormap: str = "jet",
        nan_color: Sequence[int] = (0, 0, 0),
        calibration: Mapping[str, Any] | str | Path = DEFAULT_CALIBRATION,
        chirp_cfg: str | Path | None = None,
    ) -> None:
        given = {k: v for k, v in locals().items() if k in _RIG}
        board_fields = load_board(board, "radar") if board is not None else {}
        if chirp_cfg is not None:  # the TI .cfg the radar runs: its chirp profile over the board's
            board_fields = (
                board_fields | load_cfg(user_path(chirp_cfg, "sensor.mmwave.chirp_cfg")).sensor_params()
            )
        unknown = set(board_fields) - set(_RIG)
        if unknown:
            raise ValueError(f"board '{board}': unknown field(s) {sorted(unknown)}; allowed: {sorted(_RIG)}")
        p = layered(given, board_fields, _RIG)
        _warn_if_sweep_changed(board, board_fields, given)
        self.board = None if board is None else str(board)
        n = int(p["n_samples"])
        if p["slope_mhz_per_us"] is not None and p["sample_rate_msps"] is not None:
            slope, fs = float(p["slope_mhz_per_us"]) * 1e12, float(p["sample_rate_msps"]) * 1e6
        else:  # only the swept bandwidth matters: choose fs = n samples per µs
            fs = 1e6 * n
            slope = float(p["bandwidth_ghz"]) * 1e9 * fs / n
        for name in ("n_chirps", "n_samples", "n_az", "n_el"):
            if int(p[name]) < 1:
                raise ValueError(f"{name} must be >= 1, got {p[name]}")
        if not (slope > 0 and fs > 0 and float(p["start_freq_ghz"]) > 0):
            raise ValueError(
                "start_freq_ghz, slope_mhz_per_us / bandwidth_ghz and sample_rate_msps must be > 0"
            )
        self.profile = ChirpProfile(float(p["start_freq_ghz"]) * 1e9, slope, fs, n, int(p["n_chirps"]))
        self.n_chirps, self.n_samples = self.profile.n_chirps, n
        self.start_freq_hz = self.profile.start_freq_hz
        self.bandwidth_hz = self.profile.bandwidth_hz
        self.range_resolution = self.profile.range_resolution
        self._set_geometry(p)
        if combine not in ("sum", "max"):
            raise ValueError(f"combine: expected 'sum' or 'max', got {combine!r}")
        self.combine = combine
        self.min_range_m, self.max_range_m = float(min_range_m), float(max_range_m)
        self.clutter_removal = bool(clutter_removal)
        self.azimuth_deg = np.linspace(float(p["az_min_deg"]), float(p["az_max_deg"]), int(p["n_az"]))
        self.elevation_deg = np.linspace(float(p["el_min_deg"]), float(p["el_max_deg"]), int(p["n_el"]))
        self.floor_db = float(floor_db)
        self.noise_std = float(noise_std)
        self.snr_db = None if snr_db is None else float(snr_db)
        self.mount_xyz = tuple(float(v) for v in mount_xyz)
        self.cmap = make_colormap(vmin, vmax, colormap, nan_color, dynamic_range_db, reference_db)
        self.calibration = load_calibration(calibration, "mmwave")
        self.calibration_problem = default_calibration_problem(
            "mmwave", calibration, DEFAULT_CALIBRATION, grid_extent(p), grid_extent(SYNTHETIC_GRID)
        )

        self._set_range_gate(self.profile.ranges_m, self.range_resolution)
        window = np.hanning(n)
        dft = np.exp(-2j * np.pi * np.outer(np.arange(n), self.range_bins) / n)
        #: windowed DFT at the gated bins, scaled so a unit-amplitude return peaks at 1: (n_samples, gated)
        self._gate_dft = (window[:, None] * dft / window.sum()).astype(np.complex64)
        self._window = window.astype(np.float32)
        self._window_gain = float(window.sum())
        self._bf = narrowband_beamformer(
            self.element_positions, self.azimuth_deg, self.elevation_deg, self.wavelength
        )
        self._torch_dft: dict[str, Any] = {}

    def _set_range_gate(self, ranges: np.ndarray, bin_m: float) -> None:
        """``range_bins``: the bins of ``ranges`` (metres, ``bin_m`` apart) in [min_range_m, max_range_m]."""
        self.range_bins = np.flatnonzero((ranges >= self.min_range_m) & (ranges <= self.max_range_m))
        if self.range_bins.size == 0:
            raise ValueError(
                f"max_range_m/min_range_m: no range bin in [{self.min_range_m}, {self.max_range_m}] m "
                f"(bins are {bin_m:.4f} m, up to {ranges[-1]:.3f} m)"
            )
        self.gated_ranges_m = ranges[self.range_bins]

    def _set_geometry(self, p: dict[str, Any]) -> None:
        lam = self.profile.wavelength
        unit = str(p["positions_unit"])
        if p["tx_positions"] is not None or p["rx_positions"] is not None:
            if p["tx_positions"] is None or p["rx_positions"] is None:
                raise ValueError("tx_positions/rx_positions: give both antenna lists, or neither")
            self.tx_positions = positions_m(p["tx_positions"], unit, lam, "tx_positions")
            self.rx_positions = positions_m(p["rx_positions"], unit, lam, "rx_positions")
        else:
            n_tx, n_rx = int(p["n_tx"]), int(p["n_rx"])
            if n_tx < 1 or n_rx < 1:
                raise ValueError(f"n_tx and n_rx must be >= 1, got n_tx={n_tx}, n_rx={n_rx}")
            half = lam / 2
            self.rx_positions = np.stack([(np.arange(n_rx) - (n_rx - 1) / 2) * half, np.zeros(n_rx)], 1)
            self.tx_positions = np.stack([np.zeros(n_tx), (np.arange(n_tx) - (n_tx - 1) / 2) * half], 1)
        self.n_tx, self.n_rx = len(self.tx_positions), len(self.rx_positions)
        #: virtual array (K = n_tx * n_rx, 2), tx-major: row m * n_rx + n is TX m with RX n
        self.element_positions = (self.tx_positions[:, None, :] + self.rx_positions[None, :, :]).reshape(
            -1, 2
        )

    @property
    def wavelength(self) -> float:
        """Wavelength at the centre of the sampled sweep, metres."""
        return self.profile.wavelength

    @property
    def raw_shape(self) -> tuple[int, int, int, int]:
        return (self.n_tx, self.n_rx, self.n_chirps, self.n_samples)

    @property
    def beamwidth_deg(self) -> float:
        """Half-power azimuth beamwidth at boresight of the virtual array (numerical, uniform weights)."""
        return half_power_beamwidth(self.element_positions, self.wavelength)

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

    # ---- pipeline -------------------------------------------------------------------------------------
    def preprocess(self, raw: np.ndarray) -> SensorMap:
        """Documented fallbacks: NaN/Inf samples -> 0 (flag "nonfinite"); no energy in the range gate (an
        all-zero frame, or nothing but static clutter removed) -> flat map at ``floor_db`` (flag "silent");
        samples so large that float32 powers overflow are rescaled (flag "rescaled")."""
        x = self._check(raw, batched=False)[None]
        feats, flags = self._features(x)
        values = self._db(self._combined_power(feats)[0])
        values = rescaled_if_overflowed(
            values, x, lambda y: self._db(self._combined_power(self._features(y)[0])[0]), flags
        )
        if "silent" in flags:
            values = np.full_like(values, self.floor_db)
        return self._map(values, flags)

    def maps(self, raw, backend: str = "numpy"):
        """Batched power-sum maps in dB, (N, n_el, n_az): raw (N, n_tx, n_rx, n_chirps, n_samples) complex.

        ``backend="torch"`` takes a complex torch tensor (any device) and returns a torch tensor; NumPy and
        torch agree within 0.01 dB. No fallbacks here: the input must be finite.
        """
        if backend == "torch":
            import torch

            x = raw.to(torch.complex64)
            key = str(x.device)
            if key not in self._torch_dft:
                self._torch_dft[key] = torch.as_tensor(self._gate_dft, device=x.device)
            y = x @ self._torch_dft[key]
            if self.clutter_removal:
                y = y - y.mean(dim=3, keepdim=True)
            y = y.conj().reshape(x.shape[0], -1, self.n_chirps, len(self.range_bins)).permute(0, 2, 3, 1)
            feats = csm_features(y).reshape(len(x), len(self.range_bins), -1).sum(dim=1)
            power = self._bf.power(feats) / (self.n_chirps * self._k**2)
            return db(power, self.floor_db).reshape(-1, len(self.elevation_deg), len(self.azimuth_deg))
        x = self._check(raw, batched=True)
        feats, _ = self._features(x)
        return self._db(self._bf.power(feats.sum(axis=1))).reshape(
            -1, len(self.elevation_deg), len(self.azimuth_deg)
        )

    def range_maps(self, raw: np.ndarray) -> np.ndarray:
        """Per gated range bin maps in dB, (n_gated, n_el, n_az); ranges in ``gated_ranges_m``."""
        feats, _ = self._features(self._check(raw, batched=False)[None])
        return self._db(self._bf.power(feats[0])).reshape(-1, len(self.elevation_deg), len(self.azimuth_deg))

    def range_of_peak(self, raw: np.ndarray) -> np.ndarray:
        """Range (m) of the strongest gated return per direction, (n_el, n_az)."""
        return self.gated_ranges_m[np.argmax(self.range_maps(raw), axis=0)].astype(np.float32)

    def range_profile(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ranges_m, power) over all range bins, power summed over elements and averaged over chirps."""
        spec = np.fft.fft(np.asarray(raw, dtype=np.complex64) * self._window, axis=-1) / self._window_gain
        power = (np.abs(spec) ** 2).sum(axis=(0, 1)).mean(axis=0)
        return self.profile.ranges_m, power

    @property
    def _k(self) -> int:
        return self.n_tx * self.n_rx

    def _check(self, raw: np.ndarray, batched: bool) -> np.ndarray:
        x = np.asarray(raw)
        want = ("N", *self.raw_shape) if batched else self.raw_shape
        if not np.iscomplexobj(x):
            raise ValueError(
                f"raw: mmwave ADC frame must be complex (n_tx, n_rx, n_chirps, n_samples) = {want}, "
                f"got real dtype {x.dtype} with shape {x.shape}; stored frames go through from_storage()"
            )
        if x.shape[batched:] != self.raw_shape or x.ndim != 4 + batched:
            raise ValueError(
                f"raw: mmwave ADC frame shape must be {'(N, ' if batched else '('}n_tx, n_rx, n_chirps, "
                f"n_samples) = {want}, got {x.shape}"
            )
        return x

    def _snapshots(self, x: np.ndarray) -> tuple[np.ndarray, set[str]]:
        """Gated range spectra as the beamformer's snapshots (N, chirps, gated, K), conjugated (eq. 1's
        phase convention, see the module docstring)."""
        flags: set[str] = set()
        y = x.astype(np.complex64, copy=False) @ self._gate_dft  # (N, tx, rx, chirps, gated)
        if not np.isfinite(y).all():  # rare: clean the input only when needed
            finite = np.isfinite(x)
            flags.add("nonfinite")
            y = np.where(finite, x, 0).astype(np.complex64) @ self._gate_dft
        if self.clutter_removal:
            y = y - y.mean(axis=3, keepdims=True)
        return np.conj(y.reshape(len(x), self._k, self.n_chirps, -1)).transpose(0, 2, 3, 1), flags

    def _features(self, x: np.ndarray) -> tuple[np.ndarray, set[str]]:
        """Snapshots -> per-bin CSM features (N, gated, K²), normalised per snapshot and element²."""
        snap, flags = self._snapshots(x)
        feats = csm_features(snap) / np.float32(snap.shape[1] * self._k**2)
        if not feats.reshape(len(x), -1, self._k**2)[..., : self._k].any():
            flags.add("silent")
        return feats.reshape(len(x), -1, self._k**2), flags

    def _combined_power(self, feats: np.ndarray) -> np.ndarray:
        """Per-bin CSM features (N, gated, K²) -> power per direction (N, D), bins combined by ``combine``."""
        if self.combine == "max":
            return self._bf.power(feats).max(axis=1)
        return self._bf.power(feats.sum(axis=1))

    def _db(self, power: np.ndarray) -> np.ndarray:
        return db(power, self.floor_db)

    def _map(self, values: np.ndarray, flags: set[str]) -> SensorMap:
        shape = (len(self.elevation_deg), len(self.azimuth_deg))
        return SensorMap(
            values.reshape(shape).astype(np.float32),
            "dB",
            "angular",
            self.azimuth_deg.copy(),
            self.elevation_deg.copy(),
            frozenset(flags),
        )

    # ---- forward model --------------------------------------------------------------------------------
    def simulate(self, scene: Scene) -> np.ndarray:
        """Scene objects' point scatterers (RCS = radar_amplitude² per object, spread over its points) ->
        ADC frame; objects with ``radar_material`` occlude the others (omnivla.sensors.fmcw)."""
        pts, rcs, owners = [], [], []
        for i, obj in enumerate(scene.objects):
            if obj.radar_amplitude > 0:
                p = obj.radar_points()
                pts.append(p)
                rcs.append(np.full(len(p), obj.radar_amplitude**2 / len(p)))
                owners.append(np.full(len(p), i))
        if not pts:
            points, cross, owner = np.zeros((0, 3)), np.zeros(0), np.zeros(0, int)
        else:
            points = world_to_array(np.concatenate(pts), self.mount_xyz)
            cross, owner = np.concatenate(rcs), np.concatenate(owners)
        amp = np.ones(len(points))
        for i, obj in enumerate(scene.objects):
            material = getattr(obj, "radar_material", None)
            if material:
                occ = _occluder(obj, self.mount_xyz, material)
                amp = np.where(owner == i, amp, amp * occ.amplitude_factor(points))
        rng = np.random.default_rng([scene.noise_seed, zlib.crc32(b"mmwave")])
        return fmcw_frame(
            self.profile,
            self.tx_positions,
            self.rx_positions,
            points,
            cross * amp**2,
            snr_db=self.snr_db,
            noise_std=self.noise_std,
            rng=rng,
        )


def _occluder(obj: Any, mount_xyz: tuple[float, float, float], material: str) -> Occluder:
    """A scene object's volume (footprint x [0, z_top]; a disc's bounding square) in the array frame."""
    hx, hy = obj.size
    lo = world_to_array(np.array([[obj.x - hx, obj.y - hy, obj.z_top]]), mount_xyz)[0]
    hi = world_to_array(np.array([[obj.x + hx, obj.y + hy, 0.0]]), mount_xyz)[0]
    return Occluder(tuple(np.minimum(lo, hi)), tuple(np.maximum(lo, hi)), material)

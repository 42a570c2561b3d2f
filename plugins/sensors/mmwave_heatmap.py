"""mmWave radar without a DCA1000: the TI mmWave SDK demo's azimuth-elevation static heat map, read over the
UART (``omnivla.drivers.ti_uart``), as the radar's raw frame.

The demo sends, per range bin of its range FFT (``n_range_bins``: the next power of two of the chirp's ADC
samples), the zero-Doppler value of every virtual antenna (TX-major, RX-minor, as the demo's data path
orders them). So the frame is the ADC path's after its range FFT and chirp averaging, and the rest is the
``mmwave`` plugin's: the same range gate, eq. 1 delay-and-sum over the same az/el grid, bins combined, dB,
the colormap and calibration. Its values are the demo's fixed-point FFT output, so the default colour range
is relative to the frame's peak (``dynamic_range_db``) rather than absolute dB.

``simulate`` makes the heat map the demo would send from the ADC forward model (Hann-windowed range FFT of
``n_range_bins`` points, scaled so a unit return peaks at 1, averaged over chirps), so simulated datasets,
training and evaluation work as for every sensor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec
from omnivla.sensors.beamforming import SPEED_OF_LIGHT
from omnivla.sensors.scene import Scene
from omnivla_plugins.sensors.mmwave import MmWaveRadar


@SENSORS.register("mmwave_heatmap")
class MmWaveHeatmapRadar(MmWaveRadar):
    """``n_range_bins`` (default: the demo's, the next power of two of ``n_samples``); every other argument
    is the ``mmwave`` plugin's (board, chirp_cfg, range gate, grid, colormap, calibration)."""

    def __init__(
        self,
        n_range_bins: int | None = None,
        dynamic_range_db: float | None = 30.0,
        reference_db: float | str = "peak",
        **kwargs: Any,
    ) -> None:
        if kwargs.get("clutter_removal"):
            raise ValueError("clutter_removal: the heat map is the zero-Doppler (static) part already")
        super().__init__(dynamic_range_db=dynamic_range_db, reference_db=reference_db, **kwargs)
        n = self.n_samples
        self.n_range_bins = int(n_range_bins) if n_range_bins is not None else 1 << (n - 1).bit_length()
        if self.n_range_bins < n:
            raise ValueError(f"n_range_bins: {self.n_range_bins} is fewer than the chirp's {n} samples")
        p = self.profile
        bin_m = SPEED_OF_LIGHT * p.sample_rate_hz / (2 * p.slope_hz_per_s * self.n_range_bins)
        self._set_range_gate(np.arange(self.n_range_bins) * bin_m, bin_m)
        self._bin_m = bin_m

    @property
    def raw_shape(self) -> tuple[int, int]:
        return (self.n_range_bins, self._k)

    def raw_spec(self) -> RawSpec:
        return RawSpec((*self.raw_shape, 2))

    def heatmap_from_adc(self, frame: np.ndarray) -> np.ndarray:
        """What the demo sends for an ADC frame (n_tx, n_rx, n_chirps, n_samples): (n_range_bins, K)."""
        x = np.asarray(frame, dtype=np.complex64)
        spectrum = np.fft.fft(x * self._window, n=self.n_range_bins, axis=-1) / self._window_gain
        return spectrum.mean(axis=2).reshape(self._k, self.n_range_bins).T.astype(np.complex64)

    def simulate(self, scene: Scene) -> np.ndarray:
        return self.heatmap_from_adc(super().simulate(scene))

    def range_profile(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        power = (np.abs(self._check(raw, batched=False)) ** 2).sum(axis=1)
        return np.arange(self.n_range_bins) * self._bin_m, power

    def _check(self, raw: np.ndarray, batched: bool) -> np.ndarray:
        x = np.asarray(raw)
        want = ("N", *self.raw_shape) if batched else self.raw_shape
        if not np.iscomplexobj(x) or x.shape[batched:] != self.raw_shape or x.ndim != 2 + batched:
            raise ValueError(
                f"raw: the radar heat map must be complex (n_range_bins, virtual antennas) = {want}, got "
                f"{x.dtype} {x.shape} (stored frames go through from_storage())"
            )
        return x

    def _snapshots(self, x: np.ndarray) -> tuple[np.ndarray, set[str]]:
        """The gated bins' values as one snapshot each (N, 1, gated, K), conjugated as the ADC path's."""
        flags: set[str] = set()
        y = x[:, self.range_bins, :].astype(np.complex64)
        if not np.isfinite(y).all():
            flags.add("nonfinite")
            y = np.where(np.isfinite(y), y, 0).astype(np.complex64)
        return np.conj(y)[:, None], flags

    def maps(self, raw, backend: str = "numpy"):
        if backend == "torch":  # the heat map is small: the NumPy path, back on the tensor's device
            import torch

            values = super().maps(raw.detach().cpu().numpy(), "numpy")
            return torch.as_tensor(values, device=raw.device)
        return super().maps(raw, backend)

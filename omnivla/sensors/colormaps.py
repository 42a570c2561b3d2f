"""Fixed-range colormaps: the same physical value always gets the same colour, in every frame.

Per-frame normalisation would make a 20 °C can look "hot" in a cold scene; a fixed (vmin, vmax) in the
sensor's unit keeps colours comparable across frames, episodes and the train/deploy boundary. dB maps may
instead show a dynamic range below a reference level (:class:`DynamicRangeColormap`): a fixed reference
(absolute, like vmin/vmax) or the frame's peak (then colour means "dB below the strongest return").
Palettes: the OpenCV maps below and ``ironbow`` (the thermal-camera palette, an interpolated table).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np

COLORMAPS: dict[str, int] = {
    "inferno": cv2.COLORMAP_INFERNO,
    "turbo": cv2.COLORMAP_TURBO,
    "jet": cv2.COLORMAP_JET,
    "viridis": cv2.COLORMAP_VIRIDIS,
    "magma": cv2.COLORMAP_MAGMA,
    "plasma": cv2.COLORMAP_PLASMA,
    "hot": cv2.COLORMAP_HOT,
}


#: ironbow anchor colours (position in [0, 1], RGB): black, indigo, magenta, red, orange, yellow, white
_IRONBOW = (
    (0.0, (0, 0, 0)),
    (0.15, (32, 0, 140)),
    (0.35, (145, 0, 155)),
    (0.5, (210, 30, 90)),
    (0.7, (245, 120, 0)),
    (0.87, (255, 210, 40)),
    (1.0, (255, 255, 255)),
)


def colormap_names() -> list[str]:
    return sorted([*COLORMAPS, "ironbow"])


@cache
def colormap_lut(name: str) -> np.ndarray:
    """256-entry RGB lookup table, uint8 (256, 3), for an OpenCV colormap name or ``ironbow``."""
    if name == "ironbow":
        pos = np.array([p for p, _ in _IRONBOW])
        rgb = np.array([c for _, c in _IRONBOW], dtype=np.float64)
        t = np.linspace(0.0, 1.0, 256)
        lut = np.stack([np.interp(t, pos, rgb[:, i]) for i in range(3)], 1).round().astype(np.uint8)
        lut.setflags(write=False)
        return lut
    if name not in COLORMAPS:
        raise ValueError(f"unknown colormap '{name}'; known colormaps: {', '.join(colormap_names())}")
    ramp = np.arange(256, dtype=np.uint8).reshape(256, 1)
    lut = cv2.applyColorMap(ramp, COLORMAPS[name])[:, 0, ::-1].copy()  # OpenCV gives BGR
    lut.setflags(write=False)
    return lut


@dataclass(frozen=True)
class FixedColormap:
    """Maps values in [vmin, vmax] (sensor units) to colours; values outside are clipped, NaN -> nan_color."""

    vmin: float
    vmax: float
    name: str = "inferno"
    nan_color: tuple[int, int, int] = (0, 0, 0)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.vmin) and np.isfinite(self.vmax) and self.vmax > self.vmin):
            raise ValueError(
                f"colormap range needs finite vmin < vmax, got vmin={self.vmin}, vmax={self.vmax}"
            )
        colormap_lut(self.name)  # validates the name
        color = tuple(int(c) for c in self.nan_color)
        if len(color) != 3 or not all(0 <= c <= 255 for c in color):
            raise ValueError(f"nan_color must be three ints in 0..255 (RGB), got {self.nan_color!r}")
        object.__setattr__(self, "nan_color", color)

    @property
    def pixelwise(self) -> bool:
        """Each colour depends on its own pixel only, so a region of a map can be coloured on its own."""
        return True

    def __call__(self, values: np.ndarray) -> np.ndarray:
        return apply_colormap(values, self.vmin, self.vmax, self.name, self.nan_color)


def apply_colormap(
    values: np.ndarray,
    vmin: float,
    vmax: float,
    name: str = "inferno",
    nan_color: Sequence[int] = (0, 0, 0),
) -> np.ndarray:
    """float (H, W) -> uint8 (H, W, 3) RGB with a fixed physical range; NaN (outside FOV) -> nan_color."""
    v = np.asarray(values, dtype=np.float32)
    if v.ndim != 2:
        raise ValueError(f"colormap input must be 2-D (H, W), got shape {v.shape}")
    if not vmax > vmin:
        raise ValueError(f"colormap range needs vmin < vmax, got vmin={vmin}, vmax={vmax}")
    # In place on one float32 temporary, then OpenCV's LUT: a few passes over the frame (480 x 640 in ~1 ms).
    scale = np.float32(255.0 / (vmax - vmin))
    scaled = np.subtract(v, np.float32(vmin), dtype=np.float32)
    np.multiply(scaled, scale, out=scaled)
    np.clip(scaled, 0.0, 255.0, out=scaled)  # +-inf are clipped like any out-of-range value; NaN stays NaN
    nan = np.isnan(scaled)
    has_nan = bool(nan.any())
    if has_nan:
        np.copyto(scaled, np.float32(0.0), where=nan)
    idx = cv2.convertScaleAbs(scaled)  # round half to even + saturate: np.rint(...).astype(uint8), one pass
    out = cv2.applyColorMap(idx, _lut_image(name))
    if has_nan:  # cv2.copyTo from a solid image: the same pixels as out[nan] = colour, ~40x faster
        cv2.copyTo(_solid(out.shape[:2], tuple(int(c) for c in nan_color)), nan.view(np.uint8), out)
    return out


#: one growing solid-colour image per NaN colour (read-only), sliced to the frame being coloured
_SOLID: dict[tuple[int, ...], np.ndarray] = {}


def _solid(hw: tuple[int, int], color: tuple[int, ...]) -> np.ndarray:
    """A (H, W, 3) uint8 view of one colour; grown, never rebuilt per call (region sizes vary per frame)."""
    buf = _SOLID.get(color)
    if buf is None or buf.shape[0] < hw[0] or buf.shape[1] < hw[1]:
        old = buf.shape[:2] if buf is not None else (0, 0)
        buf = np.empty((max(hw[0], old[0]), max(hw[1], old[1]), 3), np.uint8)
        buf[:] = np.asarray(color, dtype=np.uint8)
        buf.setflags(write=False)
        _SOLID[color] = buf
    return buf[: hw[0], : hw[1]]


@cache
def _lut_image(name: str) -> np.ndarray:
    """The RGB LUT as the (256, 1, 3) uint8 image cv2.applyColorMap takes (it maps channels as given)."""
    return np.ascontiguousarray(colormap_lut(name).reshape(256, 1, 3))


@dataclass(frozen=True)
class DynamicRangeColormap:
    """dB maps: [reference - dynamic_range_db, reference] -> colours; ``reference_db`` a number or "peak"."""

    dynamic_range_db: float
    reference_db: float | str = "peak"
    name: str = "inferno"
    nan_color: tuple[int, int, int] = (0, 0, 0)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dynamic_range_db) and self.dynamic_range_db > 0):
            raise ValueError(
                f"dynamic_range_db must be a finite number > 0 dB, got {self.dynamic_range_db!r}"
            )
        ref = self.reference_db
        if ref != "peak" and (isinstance(ref, str) or not np.isfinite(ref)):
            raise ValueError(f"reference_db must be 'peak' or a finite level in dB, got {ref!r}")
        FixedColormap(0.0, 1.0, self.name, self.nan_color)  # validates name and colour

    @property
    def pixelwise(self) -> bool:
        """False for ``peak``: the frame's maximum sets every colour, so a region cannot be coloured alone."""
        return self.reference_db != "peak"

    def __call__(self, values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, dtype=np.float32)
        if self.reference_db == "peak":
            finite = v[np.isfinite(v)]
            ref = float(finite.max()) if finite.size else 0.0
        else:
            ref = float(self.reference_db)
        return apply_colormap(v, ref - self.dynamic_range_db, ref, self.name, self.nan_color)


def make_colormap(
    vmin: float,
    vmax: float,
    name: str = "inferno",
    nan_color: Sequence[int] = (0, 0, 0),
    dynamic_range_db: float | None = None,
    reference_db: float | str = "peak",
) -> FixedColormap | DynamicRangeColormap:
    """The sensor plugins' colormap from their config: a dynamic range when given, else [vmin, vmax]."""
    color = tuple(int(c) for c in nan_color)
    if dynamic_range_db is not None:
        return DynamicRangeColormap(float(dynamic_range_db), reference_db, name, color)
    return FixedColormap(float(vmin), float(vmax), name, color)

"""Thermal camera forward model: per-object temperature, emissivity and mask -> the °C raster it reports.

A pixel integrates radiance, not temperature: object radiance ε σ T⁴ plus reflected surroundings
(1 - ε) σ T_refl⁴ (broadband Stefan-Boltzmann, a fair approximation for 8-14 µm LWIR at room temperatures),
averaged over the pixel's sub-samples, then converted back to the temperature a radiometric camera
calibrated for ε = 1 reports. Optics blur is a Gaussian; NETD is the temporal noise std (K).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from omnivla.sensors.thermal_formats import KELVIN_OFFSET


def apparent_temperature(temp_c: np.ndarray, emissivity: np.ndarray, reflected_c: float) -> np.ndarray:
    """°C a camera set to ε = 1 reports for a surface at temp_c with emissivity ε."""
    t4 = (np.asarray(temp_c) + KELVIN_OFFSET) ** 4
    r4 = (reflected_c + KELVIN_OFFSET) ** 4
    return (np.asarray(emissivity) * t4 + (1 - np.asarray(emissivity)) * r4) ** 0.25 - KELVIN_OFFSET


def render(
    shape: tuple[int, int],
    masks: Sequence[np.ndarray],
    temps_c: Sequence[float],
    emissivities: Sequence[float],
    ambient_c: float,
    reflected_c: float | None = None,
    supersample: int = 1,
    blur_sigma_px: float = 0.0,
    netd_c: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Masks (bool, (rows*s, cols*s), later ones on top) -> float32 (rows, cols) °C with blur and noise."""
    rows, cols = shape
    s = int(supersample)
    refl = ambient_c if reflected_c is None else reflected_c
    radiance = np.full((rows * s, cols * s), (ambient_c + KELVIN_OFFSET) ** 4, dtype=np.float64)
    for mask, t, e in zip(masks, temps_c, emissivities, strict=True):
        if not 0.0 <= e <= 1.0:
            raise ValueError(f"emissivity: expected a value in [0, 1], got {e}")
        radiance[mask] = (apparent_temperature(t, e, refl) + KELVIN_OFFSET) ** 4
    rad = radiance.reshape(rows, s, cols, s).mean(axis=(1, 3))
    img = (rad**0.25 - KELVIN_OFFSET).astype(np.float32)
    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px, borderType=cv2.BORDER_REPLICATE)
    if netd_c > 0:
        rng = rng or np.random.default_rng()
        img = img + rng.normal(0.0, netd_c, img.shape).astype(np.float32)
    return img.astype(np.float32)

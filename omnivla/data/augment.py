"""Planar shift augmentation: new object placements from the demonstrations' own frames.

A hundred demonstrations show a hundred placements of the target, and a small policy trained from random
weights learns to recall them (which scene, hence where) rather than to locate: at new placements its reach
is pulled toward the placements it saw. Under a top-down camera over a planar table, with actions in the
table's x/y, shifting every image by (du, dv) pixels is the frame of the same scene moved by
(du, dv) pixels' worth of metres, so the state's and action's x/y move by exactly that: each batch then
shows placements no demonstration had, and only locating the object fits them all (the translation
augmentation of Transporter Networks, Zeng et al. 2020). Training only; never at inference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from lerobot.utils.constants import ACTION, OBS_STATE


@dataclass(frozen=True)
class PlanarFrame:
    """How a dataset's top camera maps onto the table: metres per pixel along image columns (x) and rows
    (y; negative where rows run against y), and the state/action dimensions that hold x and y."""

    metres_per_px: tuple[float, float]
    xy_dims: tuple[int, int] = (0, 1)


@dataclass(frozen=True)
class PlanarShift:
    """Shift each sample's images by a random whole number of pixels in [-max_px, max_px] per axis (edges
    repeated) and its state and action x/y by the same distance on the table."""

    frame: PlanarFrame
    max_px: int
    image_keys: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.max_px < 0:
            raise ValueError(f"max_px must be >= 0 (pixels), got {self.max_px}")

    def __call__(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> dict[str, Any]:
        state = batch[OBS_STATE]
        n = state.shape[0]
        shifts = torch.randint(-self.max_px, self.max_px + 1, (n, 2), generator=generator)
        return shift_batch(batch, shifts, self.frame, self.image_keys)


def shift_batch(
    batch: dict[str, Any], shifts: torch.Tensor, frame: PlanarFrame, image_keys: tuple[str, ...]
) -> dict[str, Any]:
    """``batch`` with sample i's images moved by ``shifts[i] = (du, dv)`` pixels (content to the right and
    down for positive values) and its state and action x/y moved by the same distance on the table."""
    out = dict(batch)
    for key in image_keys:
        out[key] = _shift_images(batch[key], shifts)
    metres = shifts.to(torch.float32) * torch.tensor(frame.metres_per_px, dtype=torch.float32)
    for key in (OBS_STATE, ACTION):
        value = batch[key]
        offset = torch.zeros(value.shape[0], value.shape[-1], dtype=value.dtype)
        offset[:, list(frame.xy_dims)] = metres.to(value.dtype)
        out[key] = value + (offset[:, None, :] if value.dim() == 3 else offset)
    return out


def _shift_images(images: torch.Tensor, shifts: torch.Tensor) -> torch.Tensor:
    """(N, C, H, W) images, each moved by its (du, dv) with the border pixels repeated."""
    m = int(shifts.abs().max())
    if m == 0:
        return images
    height, width = images.shape[-2:]
    padded = F.pad(images, (m, m, m, m), mode="replicate")
    return torch.stack(
        [
            padded[i, :, m - dv : m - dv + height, m - du : m - du + width]
            for i, (du, dv) in enumerate(shifts.tolist())
        ]
    )

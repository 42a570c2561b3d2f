"""Initialisation of tiny *random* backbones, so that they can learn from a few demonstrations on a CPU.

A pretrained ViT's position embeddings are smooth functions of the patch's (row, column): objects at nearby
places get nearby codes, and a linear read-out of the code gives the place. Randomly initialised learned
position embeddings have no such structure: each patch's code must be learned from examples at that patch,
and a hundred demonstrations leave most patches without one, so the policy cannot say where an object it
never saw at that patch is. Starting the tiny encoders from the fixed 2-D sin-cos code of MAE
(He et al., 2022) gives them the pretrained encoder's smoothness; the embeddings stay trainable.
Never applied to pretrained weights (they are loaded over it).
"""

from __future__ import annotations

import math

import torch
from torch import nn


def sincos_2d(grid: int, dim: int) -> torch.Tensor:
    """(grid * grid, dim) 2-D sin-cos position code, rows then columns (MAE's ``get_2d_sincos_pos_embed``).

    Half of the channels encode the row, half the column, each as sin/cos pairs at geometric frequencies
    from half a period over the grid (monotone: a linear read-out gives the place) to a period of 4 patches
    (nearby patches told apart); none aliases on the patch grid.
    """
    if dim % 4:
        raise ValueError(f"a 2-D sin-cos code needs a width divisible by 4, got {dim}")
    quarter = dim // 4
    lowest, highest = math.pi / grid, math.pi / 2
    steps = torch.arange(quarter, dtype=torch.float64) / max(quarter - 1, 1)
    freqs = lowest * (highest / lowest) ** steps
    pos = torch.arange(grid, dtype=torch.float64) + 0.5
    angles = pos[:, None] * freqs[None, :]  # (grid, quarter)
    code_1d = torch.cat([torch.sin(angles), torch.cos(angles)], dim=1)  # (grid, dim / 2)
    rows = code_1d[:, None, :].expand(grid, grid, dim // 2)
    cols = code_1d[None, :, :].expand(grid, grid, dim // 2)
    return torch.cat([rows, cols], dim=2).reshape(grid * grid, dim).float()


def init_position_embedding(embedding: nn.Embedding) -> None:
    """Overwrite a square ViT's (grid * grid, dim) learned position embedding with the 2-D sin-cos code."""
    n, dim = embedding.weight.shape
    grid = math.isqrt(n)
    if grid * grid != n:
        raise ValueError(f"position embedding has {n} rows: not a square grid of patches")
    with torch.no_grad():
        embedding.weight.copy_(sincos_2d(grid, dim))

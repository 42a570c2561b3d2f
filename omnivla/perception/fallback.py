"""What to do when a segmenter finds nothing: the documented, configurable empty-mask policy.

``rgb``: keep the empty mask, so eq. 3 gives the plain RGB frame (the skeleton's behaviour, the default).
``raw``: mask everything, so the policy sees the whole calibrated sensor image (VLA-RAW for that frame).
``raise``: stop with :class:`EmptyMaskError`. Every fallback is counted per sensor and logged.
"""

from __future__ import annotations

import logging
from collections import Counter

import numpy as np

log = logging.getLogger(__name__)

EMPTY_MASK_POLICIES: tuple[str, ...] = ("rgb", "raw", "raise")


class EmptyMaskError(RuntimeError):
    """The segmenter found no object and the empty-mask policy is ``raise``."""


class EmptyMaskPolicy:
    def __init__(self, policy: str = "rgb", log_every: int = 100) -> None:
        if policy not in EMPTY_MASK_POLICIES:
            raise ValueError(
                f"representation.empty_mask must be one of {', '.join(EMPTY_MASK_POLICIES)}, got '{policy}'"
            )
        self.policy = policy
        self.log_every = log_every
        self.counts: Counter[str] = Counter()

    def apply(self, sensor: str, mask: np.ndarray, phrases: list[str] | None = None) -> np.ndarray:
        if mask.any():
            return mask
        self.counts[sensor] += 1
        n = self.counts[sensor]
        what = f"segmenter found nothing for sensor '{sensor}' (phrases {phrases or []})"
        if self.policy == "raise":
            raise EmptyMaskError(f"{what}; representation.empty_mask=raise")
        if n == 1 or n % self.log_every == 0:
            log.warning("%s: empty-mask fallback '%s' (%d times so far)", what, self.policy, n)
        return np.ones_like(mask) if self.policy == "raw" else mask

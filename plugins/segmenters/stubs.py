"""Model-free segmenters: ``oracle`` (masks the data provides) and ``full`` (everything)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from omnivla.perception.segmenter import OBJECT_LABELS_KEY, Segmenter
from omnivla.registry import SEGMENTERS


@SEGMENTERS.register("oracle")
class OracleSegmenter(Segmenter):
    """Union of the per-object masks stored with the data (the simulator's segmentation render)."""

    def __init__(self, labels_key: str = OBJECT_LABELS_KEY) -> None:
        self.labels_key = labels_key

    def segment(self, rgb, phrases, observation: Mapping[str, Any] | None = None) -> np.ndarray:
        if observation is None or self.labels_key not in observation:
            raise KeyError(
                f"the oracle segmenter needs '{self.labels_key}' in the observation (per-object masks "
                f"from the data); use segmenter=full or a model segmenter for data without masks"
            )
        labels = np.asarray(observation[self.labels_key])
        if labels.shape != rgb.shape[:2]:
            raise ValueError(f"'{self.labels_key}' has shape {labels.shape}, the RGB frame {rgb.shape[:2]}")
        return labels > 0


@SEGMENTERS.register("full")
class FullSegmenter(Segmenter):
    """Masks the whole frame: the sensor image replaces RGB everywhere (an upper bound on overlay)."""

    def segment(self, rgb, phrases, observation=None) -> np.ndarray:
        return np.ones(rgb.shape[:2], dtype=bool)

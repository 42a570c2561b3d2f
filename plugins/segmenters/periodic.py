"""``periodic`` segmenter: run another segmenter every ``period`` frames and hold its masks in between.

On a robot segmentation (Grounded SAM 2 on a GPU: tens of ms) need not run at the control rate; the held mask
is what the policy sees until the next segmentation. A sensor's mask is recomputed at once when its phrases
change or the frame size changes; ``reset`` (episode start) forgets everything. For live inference and
closed-loop evaluation (``evaluate.py segment_every=N``); training samples are not consecutive frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from omnivla.perception.segmenter import SENSOR_NAME_KEY, Segmenter
from omnivla.registry import SEGMENTERS, build_plugin


@SEGMENTERS.register("periodic")
class PeriodicSegmenter(Segmenter):
    def __init__(self, inner: Mapping[str, Any] | Segmenter, period: int = 3) -> None:
        if int(period) < 1:
            raise ValueError(f"segmenter.period must be >= 1, got {period}")
        self.inner = (
            inner if isinstance(inner, Segmenter) else build_plugin(SEGMENTERS, inner, "segmenter.inner")
        )
        self.period = int(period)
        self._held: dict[str, tuple[int, tuple[str, ...], np.ndarray]] = {}  # sensor: (age, phrases, mask)

    def segment(self, rgb: np.ndarray, phrases: list[str], observation: Mapping[str, Any] | None = None):
        sensor = str((observation or {}).get(SENSOR_NAME_KEY, ""))
        key = tuple(phrases)
        held = self._held.get(sensor)
        if held is not None:
            age, was, mask = held
            if age + 1 < self.period and was == key and mask.shape == rgb.shape[:2]:
                self._held[sensor] = (age + 1, was, mask)
                return mask
        mask = np.asarray(self.inner.segment(rgb, phrases, observation))
        self._held[sensor] = (0, key, mask)
        return mask

    def reset(self) -> None:
        self._held.clear()
        self.inner.reset()

    def observation_keys(self) -> frozenset[str] | None:
        return self.inner.observation_keys()

    def preflight(self) -> None:
        self.inner.preflight()

    def fingerprint(self) -> dict[str, Any]:
        return {"plugin": "periodic", "inner": self.inner.fingerprint(), "period": self.period}

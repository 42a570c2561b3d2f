"""Model-free segmenters: ``oracle`` (data masks), ``full`` (everything), ``boxes`` (fixed boxes from the
config) and ``sensor`` (where the calibrated sensor value passes a threshold: a cheap baseline)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from omnivla.perception import masks as mask_ops
from omnivla.perception.segmenter import ALIGNED_KEY, OBJECT_LABELS_KEY, SENSOR_NAME_KEY, Segmenter
from omnivla.registry import SEGMENTERS


@SEGMENTERS.register("oracle")
class OracleSegmenter(Segmenter):
    """Union of the per-object masks stored with the data (the simulator's segmentation render)."""

    def __init__(self, labels_key: str = OBJECT_LABELS_KEY) -> None:
        self.labels_key = labels_key

    def observation_keys(self) -> frozenset[str]:
        return frozenset({self.labels_key})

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

    reads = frozenset()  # only what the pipeline adds (sensor name, calibrated map)

    def segment(self, rgb, phrases, observation=None) -> np.ndarray:
        return np.ones(rgb.shape[:2], dtype=bool)


@SEGMENTERS.register("boxes")
class BoxesSegmenter(Segmenter):
    """Fixed boxes ``[x0, y0, x1, y1]`` (fractions of the frame, or pixels with ``fractions: false``).

    ``boxes`` is one list for every sensor or ``{sensor: list}``; a fixed workspace region for a static
    scene, and a sanity check of calibration without any model.
    """

    reads = frozenset()  # only what the pipeline adds (sensor name, calibrated map)

    def __init__(
        self,
        boxes: Sequence[Sequence[float]] | Mapping[str, Sequence[Sequence[float]]],
        fractions: bool = True,
    ) -> None:
        if isinstance(boxes, Mapping):
            self.boxes = {str(k): [list(map(float, b)) for b in v] for k, v in boxes.items()}
        else:
            self.boxes = [list(map(float, b)) for b in boxes]
        self.fractions = bool(fractions)
        for name, group in self.boxes.items() if isinstance(self.boxes, dict) else [("*", self.boxes)]:
            try:
                mask_ops.box_mask(group, (100, 100), fractions=False)  # shape checks only
            except ValueError as exc:
                raise ValueError(f"segmenter.boxes ({name}): {exc}") from None

    def segment(self, rgb, phrases, observation=None) -> np.ndarray:
        boxes = self.boxes
        if isinstance(boxes, dict):
            sensor = (observation or {}).get(SENSOR_NAME_KEY)
            if sensor not in boxes:
                raise KeyError(
                    f"segmenter.boxes has no boxes for sensor '{sensor}' (it has: {sorted(boxes)})"
                )
            boxes = boxes[sensor]
        return mask_ops.box_mask(boxes, rgb.shape[:2], fractions=self.fractions)


@SEGMENTERS.register("sensor")
class SensorThresholdSegmenter(Segmenter):
    """Where the calibrated sensor value is >= ``thresholds[sensor]`` (°C or dB; ``above: false`` flips it).

    No model and no phrases: hot objects for thermal, strong reflectors for radar, loud sources for the
    microphone array. Pixels outside the sensor's field of view (NaN) are never masked.
    """

    reads = frozenset()  # only what the pipeline adds (sensor name, calibrated map)

    def __init__(
        self,
        thresholds: Mapping[str, float],
        above: bool = True,
        min_region_px: int = 0,
        dilate_px: int = 0,
    ) -> None:
        self.thresholds = {str(k): float(v) for k, v in thresholds.items()}
        self.above = bool(above)
        self.min_region_px = int(min_region_px)
        self.dilate_px = int(dilate_px)

    def segment(self, rgb, phrases, observation=None) -> np.ndarray:
        observation = observation or {}
        sensor = observation.get(SENSOR_NAME_KEY)
        if ALIGNED_KEY not in observation:
            raise KeyError(
                f"the sensor segmenter needs the calibrated map '{ALIGNED_KEY}' in the observation "
                "(SensorPipeline provides it)"
            )
        if sensor not in self.thresholds:
            raise KeyError(
                f"segmenter.thresholds has no threshold for sensor '{sensor}' "
                f"(it has: {sorted(self.thresholds)})"
            )
        aligned = np.asarray(observation[ALIGNED_KEY], dtype=np.float32)
        if aligned.shape != rgb.shape[:2]:
            raise ValueError(
                f"calibrated map of '{sensor}' is {aligned.shape}, the RGB frame {rgb.shape[:2]}"
            )
        with np.errstate(invalid="ignore"):
            t = self.thresholds[sensor]
            mask = aligned >= t if self.above else aligned <= t
        mask &= np.isfinite(aligned)
        return mask_ops.clean(mask, self.min_region_px, self.dilate_px)

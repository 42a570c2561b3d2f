"""Segmenter and prompter contracts.

A segmenter turns an RGB frame and object phrases into a boolean mask of the task-relevant objects; a
prompter names those objects. Models (Grounded SAM 2, GPT-4o) and stubs share these interfaces.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: dataset key of per-object label maps (uint8 (H, W), 0 = background, k = k-th object)
OBJECT_LABELS_KEY = "observation.object_labels"
#: observation keys the pipeline adds for the sensor being masked (model-free segmenters read them)
SENSOR_NAME_KEY = "omnivla.sensor"
ALIGNED_KEY = "omnivla.aligned"


class Segmenter(ABC):
    registry_name: str
    #: the dataset keys :meth:`segment` reads (see :meth:`observation_keys`); None: any key may be read
    reads: frozenset[str] | None = None

    @abstractmethod
    def segment(
        self, rgb: np.ndarray, phrases: list[str], observation: Mapping[str, Any] | None = None
    ) -> np.ndarray:
        """bool (H, W): union of the masks of ``phrases`` in ``rgb`` (uint8 (H, W, 3)).

        ``observation`` gives stubs such as ``oracle`` access to data-provided masks; the pipeline adds
        ``SENSOR_NAME_KEY`` (the sensor's name) and ``ALIGNED_KEY`` (its calibrated float map, NaN outside
        its field of view).
        """

    def segment_batch(
        self,
        rgbs: Sequence[np.ndarray],
        phrases: Sequence[list[str]],
        observations: Sequence[Mapping[str, Any] | None] | None = None,
    ) -> list[np.ndarray]:
        """One mask per frame; model segmenters override this to batch the forward passes."""
        observations = observations or [None] * len(rgbs)
        return [self.segment(r, p, o) for r, p, o in zip(rgbs, phrases, observations, strict=True)]

    def observation_keys(self) -> frozenset[str] | None:
        """The dataset keys :meth:`segment` reads from ``observation`` (besides those the pipeline adds), so
        a reader may leave the others out; ``None`` (the default) means any key may be read."""
        return self.reads

    def preflight(self) -> None:  # noqa: B027 (optional hook)
        """Check, fast, that the segmenter can run (models loadable); model segmenters override it."""

    def reset(self) -> None:  # noqa: B027 (optional hook)
        """Forget temporal state (tracked masks) at an episode boundary; stateless segmenters ignore it."""

    def fingerprint(self) -> dict[str, Any]:
        """Every setting that changes the masks (keys precomputed images); default: the public attributes."""
        return public_settings(self)


class Prompter(ABC):
    registry_name: str

    @abstractmethod
    def phrases(self, task: str, rgb: np.ndarray | None, sensor: str) -> list[str]:
        """Short object phrases for ``sensor`` in this task, e.g. ["drink can"]."""

    def fingerprint(self) -> dict[str, Any]:
        """Every setting that changes the phrases (keys precomputed images)."""
        return public_settings(self)


def public_settings(plugin: object) -> dict[str, Any]:
    """``{"plugin": name}`` and the plugin's public attributes, sorted: the default fingerprint."""
    return {"plugin": getattr(plugin, "registry_name", type(plugin).__name__)} | {
        k: v for k, v in sorted(vars(plugin).items()) if not k.startswith("_")
    }


def check_mask(mask: np.ndarray, hw: tuple[int, int], who: str) -> np.ndarray:
    """A segmenter's output must be bool (H, W) like the frame; say which segmenter broke the contract."""
    mask = np.asarray(mask)
    if mask.dtype != np.bool_ or mask.shape != tuple(hw):
        raise ValueError(f"segmenter '{who}' returned a {mask.dtype} {mask.shape} mask; expected bool {hw}")
    return mask

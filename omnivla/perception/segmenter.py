"""Segmenter and prompter contracts.

A segmenter turns an RGB frame and object phrases into a boolean mask of the task-relevant objects; a
prompter names those objects. Models (Grounded SAM 2, GPT-4o) and stubs share these interfaces.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

#: dataset key of per-object label maps (uint8 (H, W), 0 = background, k = k-th object)
OBJECT_LABELS_KEY = "observation.object_labels"


class Segmenter(ABC):
    registry_name: str

    @abstractmethod
    def segment(
        self, rgb: np.ndarray, phrases: list[str], observation: Mapping[str, Any] | None = None
    ) -> np.ndarray:
        """bool (H, W): union of the masks of ``phrases`` in ``rgb`` (uint8 (H, W, 3)).

        ``observation`` gives stubs such as ``oracle`` access to data-provided masks.
        """


class Prompter(ABC):
    registry_name: str

    @abstractmethod
    def phrases(self, task: str, rgb: np.ndarray | None, sensor: str) -> list[str]:
        """Short object phrases for ``sensor`` in this task, e.g. ["drink can"]."""

"""A dataset sample -> the sample a policy trains on: the sensor images added by one step, assembled once per
dataset (read the images precomputed for exactly these settings, or render them from the raw streams with
the :class:`SensorPipeline`), and the raw streams, label maps and precomputed images dropped, so the policy
sees images, state and language only.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from omnivla.perception.pipeline import IMAGE_KEY_PREFIX, SensorPipeline

#: dataset keys of images written by precompute: ``observation.precomputed.<sensor>.<raw|masked>``
PRECOMPUTED_PREFIX = "observation.precomputed."
#: sample keys the policy never sees: raw sensor streams, label maps, precomputed images
SAMPLE_ONLY_PREFIXES = ("observation.sensors.", "observation.object", PRECOMPUTED_PREFIX)


def precomputed_key(sensor: str, mode: str) -> str:
    return f"{PRECOMPUTED_PREFIX}{sensor}.{mode}"


class SampleStep(Protocol):
    def __call__(self, sample: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        """The policy images this step makes from ``sample``."""

    def reads(self, features: Collection[str]) -> set[str]:
        """The sample-only keys among ``features`` that this step reads."""


@dataclass(frozen=True)
class ReadPrecomputed:
    """Images precomputed for these settings (``observation.precomputed.<sensor>.<mode>``), used as stored."""

    sensors: tuple[str, ...]
    mode: str

    def __call__(self, sample: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        out = {}
        for name in self.sensors:
            image = sample[precomputed_key(name, self.mode)]
            out[IMAGE_KEY_PREFIX + name] = image[-1] if image.ndim == 4 else image
        return out

    def reads(self, features: Collection[str]) -> set[str]:
        return {precomputed_key(name, self.mode) for name in self.sensors}


@dataclass(frozen=True)
class RenderFromStreams:
    """The pipeline's images for its representation, computed from the sample's RGB frame and raw streams."""

    pipeline: SensorPipeline

    def __call__(self, sample: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        rgb = to_uint8_hwc(sample[self.pipeline.rgb_key])
        raw = self.pipeline.raw_frames(sample)
        observation = {
            k: np.asarray(v) for k, v in sample.items() if isinstance(v, torch.Tensor | np.ndarray)
        }
        images = self.pipeline.images(rgb, raw, sample.get("task", ""), observation)
        return {IMAGE_KEY_PREFIX + name: to_float_chw(image) for name, image in images.items()}

    def reads(self, features: Collection[str]) -> set[str]:
        """The sensors' raw streams, and for ``masked`` the keys the segmenter reads
        (:meth:`Segmenter.observation_keys`, e.g. the oracle's label maps; any raw stream or label map for a
        segmenter that does not say)."""
        read = set(self.pipeline.raw_keys.values())
        if self.pipeline.mode != "masked":
            return read
        wanted = self.pipeline.segmenter.observation_keys()
        if wanted is None:
            return read | {k for k in features if not k.startswith(PRECOMPUTED_PREFIX)}
        return read | set(wanted)


@dataclass(frozen=True)
class SampleTransform:
    """Dataset sample (torch, images float CHW in [0, 1]) -> policy sample; assembled once per dataset."""

    steps: tuple[SampleStep, ...]

    @classmethod
    def assemble(cls, pipeline: SensorPipeline, precomputed: bool = False) -> SampleTransform:
        """``precomputed``: the dataset holds images precomputed for exactly this pipeline's settings
        (:func:`omnivla.data.precomputed.precomputed_matches`); they are read instead of recomputed."""
        if pipeline.mode == "rgb":
            return cls(())
        if precomputed:
            return cls((ReadPrecomputed(tuple(pipeline.sensors), pipeline.mode),))
        return cls((RenderFromStreams(pipeline),))

    @property
    def reads_precomputed(self) -> bool:
        return any(isinstance(step, ReadPrecomputed) for step in self.steps)

    def images(self, sample: Mapping[str, Any]) -> dict[str, torch.Tensor]:
        """The policy images the steps make from ``sample``."""
        out: dict[str, torch.Tensor] = {}
        for step in self.steps:
            out.update(step(sample))
        return out

    def __call__(
        self, sample: Mapping[str, Any], images: Mapping[str, torch.Tensor] | None = None
    ) -> dict[str, Any]:
        """The policy sample; ``images``: this sample's :meth:`images`, computed before (a cache)."""
        out = {k: v for k, v in sample.items() if not k.startswith(SAMPLE_ONLY_PREFIXES)}
        out.update(self.images(sample) if images is None else images)
        return out

    def unused_keys(self, features: Collection[str]) -> set[str]:
        """The keys of a dataset's ``features`` this transform never reads (and drops), so a reader may leave
        them out of the samples: the output is the same."""
        dropped = {key for key in features if key.startswith(SAMPLE_ONLY_PREFIXES)}
        read = set().union(*(step.reads(dropped) for step in self.steps))
        return dropped - read


def to_uint8_hwc(image: torch.Tensor) -> np.ndarray:
    """Float CHW [0, 1] (lerobot's decoded frames) -> uint8 HWC, exact for frames stored as uint8."""
    if image.ndim == 4:  # (T, C, H, W) with a single observation step
        image = image[-1]
    return (image.permute(1, 2, 0).clamp(0, 1) * 255.0).round().to(torch.uint8).numpy()


def to_float_chw(image: np.ndarray) -> torch.Tensor:
    """uint8 HWC -> float CHW in [0, 1], as lerobot returns decoded frames (the inverse of
    :func:`to_uint8_hwc`). The frame is copied (converted to float32 first), so read-only arrays are fine."""
    return torch.from_numpy(np.asarray(image).astype(np.float32)).permute(2, 0, 1).div_(255.0)

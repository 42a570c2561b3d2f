"""The sensor pipeline's steps: small immutable callables, each taking the frames of one call and returning
them with what it adds (calibrated maps, masks, the policy's images), in the manner of openpi's transform
groups. :class:`~omnivla.perception.pipeline.SensorPipeline` assembles them once from its config; nothing
reconfigures a step, and every caller (training, precompute, previews, inference) runs the same ones.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from omnivla.perception.fallback import EmptyMaskPolicy
from omnivla.perception.representation import compose
from omnivla.perception.roi import FrameMaps, LazyObservation, SensorFrame, compose_masked
from omnivla.perception.segmenter import ALIGNED_KEY, SENSOR_NAME_KEY, Prompter, Segmenter, check_mask
from omnivla.sensors.base import SensorPlugin


@dataclass(frozen=True)
class Frames:
    """The frames of one call (one or more of an episode, in order) and what the steps made of them.

    ``raws`` may lack a sensor (a missing stream at inference): the steps skip it and :class:`BlankMissing`
    gives it a blank image. ``phrases`` given up front (one list per sensor for every frame, e.g. asked once
    per episode by precompute) are used instead of asking the prompter.
    """

    rgbs: tuple[np.ndarray, ...]
    raws: tuple[Mapping[str, np.ndarray], ...]
    tasks: tuple[str, ...]
    observations: tuple[Mapping | None, ...]
    #: compute every sensor's full calibrated map and image now (previews, precompute read them); else only
    #: what eq. 3 needs inside each mask's bounding box, the rest on first lookup
    full_maps: bool = True
    given_phrases: Mapping[str, list[str]] | None = None
    sensor_frames: tuple[dict[str, SensorFrame], ...] = ()
    masks: tuple[dict[str, np.ndarray], ...] = ()
    phrases: tuple[dict[str, list[str]], ...] = ()
    images: tuple[dict[str, np.ndarray], ...] = ()

    @classmethod
    def of(
        cls,
        rgbs: Sequence[np.ndarray],
        raws: Sequence[Mapping[str, np.ndarray]],
        tasks: Sequence[str],
        observations: Sequence[Mapping | None] | None = None,
        full_maps: bool = True,
        phrases: Mapping[str, list[str]] | None = None,
    ) -> Frames:
        observations = tuple(observations or [None] * len(rgbs))
        if not len(rgbs) == len(raws) == len(tasks) == len(observations):
            raise ValueError(
                f"one raw frame, task and observation per RGB frame: got {len(rgbs)} RGB, {len(raws)} raw, "
                f"{len(tasks)} tasks, {len(observations)} observations"
            )
        return cls(tuple(rgbs), tuple(raws), tuple(tasks), observations, full_maps, phrases)

    def with_(self, **changes) -> Frames:
        return dataclasses.replace(self, **changes)


class Step(Protocol):
    def __call__(self, frames: Frames) -> Frames: ...


def run(steps: Sequence[Step], frames: Frames, timings: dict[str, float] | None = None) -> Frames:
    """The steps in order; ``timings`` (if given) gets each step's seconds under its class name."""
    for step in steps:
        start = time.perf_counter()
        frames = step(frames)
        if timings is not None:
            name = type(step).__name__
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - start
    return frames


@dataclass(frozen=True)
class Calibrate:
    """Raw sensor frames -> calibrated sensor maps in the RGB frame (:class:`SensorFrame`, computed
    lazily)."""

    sensors: Mapping[str, SensorPlugin]

    def __call__(self, frames: Frames) -> Frames:
        out = []
        for rgb, raw in zip(frames.rgbs, frames.raws, strict=True):
            hw = rgb.shape[:2]
            f = {n: SensorFrame(s, s.preprocess(raw[n]), hw) for n, s in self.sensors.items() if n in raw}
            if frames.full_maps:
                for frame in f.values():
                    frame.image  # noqa: B018  (computes and keeps the calibrated map and the image)
            out.append(f)
        return frames.with_(sensor_frames=tuple(out))


@dataclass(frozen=True)
class Segment:
    """Phrases (given, or asked of the prompter per frame) -> one mask per sensor per frame; the segmenter
    sees all frames of a sensor in one batch, and an empty mask goes through the empty-mask policy."""

    segmenter: Segmenter
    prompter: Prompter
    fallback: EmptyMaskPolicy

    def __call__(self, frames: Frames) -> Frames:
        masks: list[dict[str, np.ndarray]] = [{} for _ in frames.rgbs]
        phrases: list[dict[str, list[str]]] = [{} for _ in frames.rgbs]
        present = frames.sensor_frames[0] if frames.sensor_frames else {}
        given = frames.given_phrases or {}
        for name in present:
            asked = [
                given[name] if name in given else self.prompter.phrases(t, rgb, name)
                for t, rgb in zip(frames.tasks, frames.rgbs, strict=True)
            ]
            views = [
                LazyObservation({**(o or {}), SENSOR_NAME_KEY: name}, ALIGNED_KEY, _aligned_of(f[name]))
                for o, f in zip(frames.observations, frames.sensor_frames, strict=True)
            ]
            found = self.segmenter.segment_batch(list(frames.rgbs), asked, views)
            for i, (rgb, p, m) in enumerate(zip(frames.rgbs, asked, found, strict=True)):
                m = check_mask(m, rgb.shape[:2], self.segmenter.registry_name)
                masks[i][name] = self.fallback.apply(name, m, p)
                phrases[i][name] = p
        return frames.with_(masks=tuple(masks), phrases=tuple(phrases))


@dataclass(frozen=True)
class ComposeMasked:
    """Eq. 3: the colormapped sensor image blended into the RGB frame inside each mask (OmniVLA's images)."""

    alpha: float | Mapping[str, float]

    def __call__(self, frames: Frames) -> Frames:
        images = tuple(
            compose_masked(rgb, f, m, self.alpha)
            for rgb, f, m in zip(frames.rgbs, frames.sensor_frames, frames.masks, strict=True)
        )
        return frames.with_(images=images)


@dataclass(frozen=True)
class ComposeRaw:
    """The whole calibrated sensor image, no mask and no overlay (VLA-RAW's images)."""

    alpha: float | Mapping[str, float]

    def __call__(self, frames: Frames) -> Frames:
        images = tuple(
            compose("raw", rgb, FrameMaps(f, "image"), {}, self.alpha)
            for rgb, f in zip(frames.rgbs, frames.sensor_frames, strict=True)
        )
        return frames.with_(images=images)


@dataclass(frozen=True)
class BlankMissing:
    """A sensor whose raw frame was not given: nothing measured, so nothing overlaid (``masked``: the RGB
    frame) or no signal (``raw``: black)."""

    sensors: tuple[str, ...]
    mode: str

    def __call__(self, frames: Frames) -> Frames:
        images = tuple(
            {n: made[n] if n in raw else self.blank(rgb) for n in self.sensors}
            for rgb, raw, made in zip(frames.rgbs, frames.raws, frames.images, strict=True)
        )
        return frames.with_(images=images)

    def blank(self, rgb: np.ndarray) -> np.ndarray:
        return rgb.copy() if self.mode == "masked" else np.zeros_like(rgb)


def _aligned_of(frame: SensorFrame) -> Callable[[], np.ndarray]:
    """The frame's full calibrated map, computed when a segmenter first asks for it."""
    return lambda: frame.aligned

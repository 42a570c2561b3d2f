"""The sensor pipeline as one object: raw sensor frames + RGB -> the images the policy sees.

Training on the fly (through :mod:`omnivla.perception.samples`), precompute, previews and live inference all
run the same steps (:mod:`omnivla.perception.steps`), so the pixels a policy was trained on are the pixels it
acts on.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from omnivla.config_utils import plain
from omnivla.perception.fallback import EmptyMaskPolicy
from omnivla.perception.representation import MODES
from omnivla.perception.roi import FrameMaps
from omnivla.perception.segmenter import Prompter, Segmenter
from omnivla.perception.steps import (
    BlankMissing,
    Calibrate,
    ComposeMasked,
    ComposeRaw,
    Frames,
    Segment,
    Step,
    run,
)
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS, build_plugin
from omnivla.sensors.base import SensorPlugin

IMAGE_KEY_PREFIX = "observation.images."


def resolved_sensor_config(sensor_cfg, sensors: Mapping[str, SensorPlugin]) -> dict[str, Any]:
    """The sensor config with calibration files replaced by their contents.

    Fingerprints and checkpoints then change when a calibration file's numbers do, and a checkpoint alone
    rebuilds the pipeline it was trained with.
    """
    spec = plain(sensor_cfg) or {}
    for name, sensor in sensors.items():
        calibration = getattr(sensor, "calibration", None)
        if hasattr(calibration, "to_dict") and isinstance(spec.get(name), dict):
            spec[name]["calibration"] = calibration.to_dict()
    return spec


@dataclass
class Rendered:
    """Everything one frame produces: calibrated maps, sensor images, masks and the policy's images.

    ``aligned`` and ``raw`` are read-only mappings; rendered with ``full_maps=False`` their full-frame
    arrays are computed on first lookup (``masked`` needed them only inside each mask's bounding box).
    """

    aligned: Mapping[str, np.ndarray]
    raw: Mapping[str, np.ndarray]
    masks: dict[str, np.ndarray]
    masked: dict[str, np.ndarray]
    phrases: dict[str, list[str]]


@dataclass(frozen=True)
class SensorPipeline:
    """Raw sensor frames -> sensor images for the policy: the steps of :mod:`omnivla.perception.steps`,
    assembled once from the config (:meth:`from_config`). Immutable, and nothing reconfigures it: what a
    caller needs beyond the config (background prompt refresh, segmenting every n-th frame) is an argument of
    :meth:`from_config`; a missing sensor at inference is blanked by a step, not by another pipeline."""

    sensors: dict[str, SensorPlugin]
    mode: str
    segmenter: Segmenter
    prompter: Prompter
    alpha: float | dict[str, float]
    rgb_key: str
    empty_mask: str = "rgb"
    #: the resolved config the pipeline was built from (keys precomputed images); None: derived from objects
    spec: dict | None = None
    #: every product of a frame (calibrated maps, masks, eq. 3 images): previews and precompute
    render_steps: tuple[Step, ...] = field(init=False)
    #: the policy's images for ``mode`` (none for ``rgb``): training on the fly and inference
    image_steps: tuple[Step, ...] = field(init=False)
    fallback: EmptyMaskPolicy = field(init=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"representation.mode must be one of {MODES}, got '{self.mode}'")
        fallback = EmptyMaskPolicy(self.empty_mask)
        calibrate = Calibrate(self.sensors)
        segment = Segment(self.segmenter, self.prompter, fallback)
        masked = ComposeMasked(self.alpha)
        blank = BlankMissing(tuple(self.sensors), self.mode)
        image_steps = {
            "rgb": (),
            "raw": (calibrate, ComposeRaw(self.alpha), blank),
            "masked": (calibrate, segment, masked, blank),
        }[self.mode]
        object.__setattr__(self, "fallback", fallback)
        object.__setattr__(self, "render_steps", (calibrate, segment, masked))
        object.__setattr__(self, "image_steps", image_steps)

    @classmethod
    def from_config(
        cls,
        sensor_cfg,
        representation_cfg,
        segmenter_cfg,
        prompter_cfg,
        rgb_key: str,
        prompt_refresh_s: float | None = None,
        segment_every: int = 1,
    ) -> SensorPipeline:
        """The pipeline of these config groups. On a robot (evaluation, deployment) ``prompt_refresh_s`` asks
        the prompter in a background thread every so many seconds (the control loop never waits for it) and
        ``segment_every`` runs the segmenter on every n-th frame (the masks are tracked in between)."""
        sensors = {
            name: build_plugin(SENSORS, option, f"sensor.{name}")
            for name, option in (sensor_cfg or {}).items()
        }
        if representation_cfg["mode"] != "rgb":  # sensor images are calibrated: a wrong calibration fails now
            for sensor in sensors.values():
                getattr(sensor, "check_calibration", lambda: None)()
        alpha = representation_cfg.get("alpha", 1.0)
        empty_mask = representation_cfg.get("empty_mask", "rgb")
        spec = {
            "sensor": resolved_sensor_config(sensor_cfg, sensors),
            "alpha": plain(alpha),
            "empty_mask": empty_mask,
            "segmenter": plain(segmenter_cfg),
            "prompter": plain(prompter_cfg),
        }
        segmenter = build_plugin(SEGMENTERS, segmenter_cfg, "segmenter")
        prompter = build_plugin(PROMPTERS, prompter_cfg, "prompter")
        if segment_every > 1:
            segmenter = SEGMENTERS.build("periodic", inner=segmenter, period=int(segment_every))
        if prompt_refresh_s and getattr(prompter, "registry_name", None) != "refreshing":
            prompter = PROMPTERS.build("refreshing", inner=prompter, period_s=float(prompt_refresh_s))
        return cls(
            sensors=sensors,
            mode=representation_cfg["mode"],
            segmenter=segmenter,
            prompter=prompter,
            alpha=alpha,
            rgb_key=rgb_key,
            empty_mask=empty_mask,
            spec=spec,
        )

    @property
    def sensor_image_keys(self) -> list[str]:
        """Policy image keys of the sensor images (none for the rgb representation)."""
        return [] if self.mode == "rgb" else [IMAGE_KEY_PREFIX + name for name in self.sensors]

    @property
    def raw_keys(self) -> dict[str, str]:
        return {name: s.raw_key for name, s in self.sensors.items()}

    def fingerprint(self) -> str:
        """Hash of every setting that changes the pixels (calibration, colormap range, alpha, segmenter and
        prompter settings with their phrases, empty-mask policy); precomputed images are keyed by it."""
        spec = self.spec or {
            "sensor": {n: _public(s) for n, s in self.sensors.items()},
            "alpha": self.alpha,
            "empty_mask": self.empty_mask,
        }
        spec = spec | {"segmenter": self.segmenter.fingerprint(), "prompter": self.prompter.fingerprint()}
        blob = json.dumps(spec, sort_keys=True, default=_json_default)
        return hashlib.sha1(blob.encode()).hexdigest()[:12]

    def reset(self) -> None:
        """Episode boundary: segmenters that track masks between detections start over."""
        self.segmenter.reset()

    def render_batch(
        self,
        rgbs: Sequence[np.ndarray],
        raws: Sequence[Mapping[str, np.ndarray]],
        tasks: Sequence[str],
        observations: Sequence[Mapping | None] | None = None,
        masks: bool = True,
        full_maps: bool = True,
        phrases: Mapping[str, list[str]] | None = None,
    ) -> list[Rendered]:
        """Frames of one episode in order; the segmenter sees all frames of a sensor in one batch.

        ``full_maps`` computes every sensor's full calibrated map and image up front (previews, precompute
        read them). Without it, eq. 3 calibrates and colours only inside each mask's bounding box (the same
        pixels, see :mod:`omnivla.perception.roi`), and ``Rendered.aligned`` / ``.raw`` are computed if
        looked up. ``phrases`` (per sensor) are used for every frame instead of asking the prompter.
        """
        frames = Frames.of(rgbs, raws, tasks, observations, full_maps, phrases)
        frames = run(self.render_steps if masks else self.render_steps[:1], frames)
        out = [
            Rendered(FrameMaps(f, "aligned"), FrameMaps(f, "image"), {}, {}, {}) for f in frames.sensor_frames
        ]
        if masks:
            for r, m, p, image in zip(out, frames.masks, frames.phrases, frames.images, strict=True):
                r.masks, r.phrases, r.masked = m, p, image
        return out

    def render(
        self,
        rgb: np.ndarray,
        raw: Mapping[str, np.ndarray],
        task: str,
        observation: Mapping | None = None,
        full_maps: bool = True,
    ) -> Rendered:
        masks = self.mode == "masked"
        return self.render_batch([rgb], [raw], [task], [observation], masks=masks, full_maps=full_maps)[0]

    def images(
        self,
        rgb: np.ndarray,
        raw: Mapping[str, np.ndarray],
        task: str,
        observation: Mapping | None = None,
        timings: dict[str, float] | None = None,
    ) -> dict[str, np.ndarray]:
        """uint8 (H, W, 3) image per sensor for this representation (empty for ``rgb``); a sensor missing from
        ``raw`` gets a blank image (:class:`~omnivla.perception.steps.BlankMissing`).

        ``masked`` computes the sensor images inside the masks' bounding boxes only (same pixels); ``timings``
        gets each step's seconds (``Calibrate`` includes the sensors' preprocessing, e.g. beamforming)."""
        if not self.image_steps:
            return {}
        frames = Frames.of([rgb], [raw], [task], [observation], full_maps=False)
        frames = run(self.image_steps, frames, timings)
        return frames.images[0]

    def raw_frames(self, sample: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """The native raw frame of each sensor from a sample's stored streams (``observation.sensors.*``)."""
        return {name: s.from_storage(np.asarray(sample[s.raw_key])) for name, s in self.sensors.items()}


def _public(obj: Any) -> dict[str, Any]:
    return {"class": type(obj).__qualname__} | {k: v for k, v in vars(obj).items() if not k.startswith("_")}


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return hashlib.sha1(np.ascontiguousarray(value).tobytes()).hexdigest() + str(value.shape)
    if isinstance(value, np.generic):
        return value.item()
    if hasattr(value, "__dict__"):
        return _public(value)
    return repr(value)

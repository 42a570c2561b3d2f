"""The sensor pipeline as one object: raw sensor frames + RGB -> the images the policy sees.

Training (on the fly from a dataset, or reading images precomputed by :mod:`omnivla.data.precompute`),
precompute and live inference all call :meth:`SensorPipeline.render`, so the pixels a policy was trained on
are the pixels it acts on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from omnivla.config_utils import plain
from omnivla.perception.fallback import EmptyMaskPolicy
from omnivla.perception.representation import MODES, compose
from omnivla.perception.roi import FrameMaps, LazyObservation, SensorFrame, compose_masked
from omnivla.perception.segmenter import ALIGNED_KEY, SENSOR_NAME_KEY, Prompter, Segmenter, check_mask
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS, build_plugin
from omnivla.sensors.base import SensorPlugin

IMAGE_KEY_PREFIX = "observation.images."
#: dataset keys of images written by precompute: ``observation.precomputed.<sensor>.<raw|masked>``
PRECOMPUTED_PREFIX = "observation.precomputed."
#: sample keys the policy never sees: raw sensor streams, label maps, precomputed images
_SAMPLE_ONLY_PREFIXES = ("observation.sensors.", "observation.object", PRECOMPUTED_PREFIX)


def precomputed_key(sensor: str, mode: str) -> str:
    return f"{PRECOMPUTED_PREFIX}{sensor}.{mode}"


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
    """Raw sensor frames -> sensor images for the policy, built once from the config. Immutable: a caller that
    needs another segmenter, prompter or precomputed-image setting gets a copy (:meth:`replaced`), so no
    code reconfigures a pipeline another part of the program holds."""

    sensors: dict[str, SensorPlugin]
    mode: str
    segmenter: Segmenter
    prompter: Prompter
    alpha: float | dict[str, float]
    rgb_key: str
    empty_mask: str = "rgb"
    #: the resolved config the pipeline was built from (keys precomputed images); None: derived from objects
    spec: dict | None = None
    #: read ``observation.precomputed.*`` images from samples (set by the data module when they match)
    use_precomputed: bool = False
    #: the empty-mask policy and its counts; copies made by :meth:`replaced` share it
    fallback: EmptyMaskPolicy | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"representation.mode must be one of {MODES}, got '{self.mode}'")
        if self.fallback is None or self.fallback.policy != self.empty_mask:
            object.__setattr__(self, "fallback", EmptyMaskPolicy(self.empty_mask))

    def replaced(self, **changes: Any) -> SensorPipeline:
        """A copy with ``changes`` (e.g. ``segmenter=``, ``prompter=``, ``use_precomputed=``); it counts
        empty-mask fallbacks with the original (one count, one log line per run)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_config(cls, sensor_cfg, representation_cfg, segmenter_cfg, prompter_cfg, rgb_key: str):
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
        return cls(
            sensors=sensors,
            mode=representation_cfg["mode"],
            segmenter=build_plugin(SEGMENTERS, segmenter_cfg, "segmenter"),
            prompter=build_plugin(PROMPTERS, prompter_cfg, "prompter"),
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
    ) -> list[Rendered]:
        """Frames of one episode in order; the segmenter sees all frames of a sensor in one batch.

        ``full_maps`` computes every sensor's full calibrated map and image up front (previews, precompute
        read them). Without it, eq. 3 calibrates and colours only inside each mask's bounding box (the same
        pixels, see :mod:`omnivla.perception.roi`), and ``Rendered.aligned`` / ``.raw`` are computed if
        looked up.
        """
        observations = list(observations or [None] * len(rgbs))
        frames = []
        for rgb, raw in zip(rgbs, raws, strict=True):
            hw = rgb.shape[:2]
            f = {n: SensorFrame(s, s.preprocess(raw[n]), hw) for n, s in self.sensors.items()}
            if full_maps:
                for frame in f.values():
                    frame.image  # noqa: B018  (computes and keeps the calibrated map and the image)
            frames.append(f)
        out = [Rendered(FrameMaps(f, "aligned"), FrameMaps(f, "image"), {}, {}, {}) for f in frames]
        if not masks:
            return out
        for name in self.sensors:
            phrases = [self.prompter.phrases(t, rgb, name) for t, rgb in zip(tasks, rgbs, strict=True)]
            views = [
                LazyObservation({**(o or {}), SENSOR_NAME_KEY: name}, ALIGNED_KEY, _aligned_of(f[name]))
                for o, f in zip(observations, frames, strict=True)
            ]
            found = self.segmenter.segment_batch(list(rgbs), phrases, views)
            for rgb, r, p, m in zip(rgbs, out, phrases, found, strict=True):
                m = check_mask(m, rgb.shape[:2], self.segmenter.registry_name)
                r.masks[name] = self.fallback.apply(name, m, p)
                r.phrases[name] = p
        for rgb, r, f in zip(rgbs, out, frames, strict=True):
            r.masked = compose_masked(rgb, f, r.masks, self.alpha)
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
        self, rgb: np.ndarray, raw: Mapping[str, np.ndarray], task: str, observation: Mapping | None = None
    ) -> dict[str, np.ndarray]:
        """uint8 (H, W, 3) image per sensor for this representation (empty for ``rgb``).

        ``masked`` computes the sensor images inside the masks' bounding boxes only (same pixels)."""
        if self.mode == "rgb":
            return {}
        r = self.render(rgb, raw, task, observation, full_maps=False)
        return r.masked if self.mode == "masked" else compose("raw", rgb, r.raw, {}, self.alpha)

    def raw_frames(self, sample: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """The native raw frame of each sensor from a sample's stored streams (``observation.sensors.*``)."""
        return {name: s.from_storage(np.asarray(sample[s.raw_key])) for name, s in self.sensors.items()}

    def _reads_precomputed(self, keys: Collection[str]) -> bool:
        """Whether a sample with these keys gets its sensor images from precomputed streams."""
        wanted = (precomputed_key(name, self.mode) for name in self.sensors)
        return self.use_precomputed and all(key in keys for key in wanted)

    def unused_keys(self, features: Collection[str]) -> set[str]:
        """The keys of a dataset's ``features`` that :meth:`transform_sample` never reads (and drops), so a
        reader may leave them out of the samples: the output is the same.

        That is every raw stream, label map and precomputed image for ``rgb`` or when precomputed images
        are read (all but those read); for ``raw`` computed here, all but the sensors' raw streams; for
        ``masked`` computed here, all but the sensors' raw streams and the keys the segmenter reads
        (:meth:`Segmenter.observation_keys`, e.g. the oracle's label maps; all of them for a segmenter that
        does not say).
        """
        dropped = {key for key in features if key.startswith(_SAMPLE_ONLY_PREFIXES)}
        if self.mode == "rgb":
            return dropped
        if self._reads_precomputed(features):
            return dropped - {precomputed_key(name, self.mode) for name in self.sensors}
        if self.mode == "raw":  # no segmenter: the RGB frame and the sensors' raw streams only
            return dropped - set(self.raw_keys.values())
        read = self.segmenter.observation_keys()
        if read is None:  # the segmenter may read any stream of the sample
            return {key for key in dropped if key.startswith(PRECOMPUTED_PREFIX)}
        return dropped - set(self.raw_keys.values()) - set(read)

    def transform_sample(self, sample: dict[str, Any]) -> dict[str, Any]:
        """A LeRobotDataset sample (torch, images float CHW in [0, 1]) -> the same with sensor images.

        With ``use_precomputed``, images precomputed for this representation
        (``observation.precomputed.<sensor>.<mode>``) are used as they are; otherwise they are computed
        here. Raw sensor streams, label maps and precomputed streams are dropped: the policy sees images,
        state and language only (:meth:`unused_keys` names those never read).
        """
        out = {k: v for k, v in sample.items() if not k.startswith(_SAMPLE_ONLY_PREFIXES)}
        if self.mode == "rgb":
            return out
        if self._reads_precomputed(sample):
            for name in self.sensors:
                image = sample[precomputed_key(name, self.mode)]
                out[IMAGE_KEY_PREFIX + name] = image[-1] if image.ndim == 4 else image
            return out
        rgb = to_uint8_hwc(sample[self.rgb_key])
        raw = self.raw_frames(sample)
        observation = {
            k: np.asarray(v) for k, v in sample.items() if isinstance(v, torch.Tensor | np.ndarray)
        }
        images = self.images(rgb, raw, sample.get("task", ""), observation)
        for name, image in images.items():
            out[IMAGE_KEY_PREFIX + name] = to_float_chw(image)
        return out


def _aligned_of(frame: SensorFrame) -> Callable[[], np.ndarray]:
    """The frame's full calibrated map, computed when a segmenter first asks for it."""
    return lambda: frame.aligned


def to_uint8_hwc(image: torch.Tensor) -> np.ndarray:
    """Float CHW [0, 1] (lerobot's decoded frames) -> uint8 HWC, exact for frames stored as uint8."""
    if image.ndim == 4:  # (T, C, H, W) with a single observation step
        image = image[-1]
    return (image.permute(1, 2, 0).clamp(0, 1) * 255.0).round().to(torch.uint8).numpy()


def to_float_chw(image: np.ndarray) -> torch.Tensor:
    """uint8 HWC -> float CHW in [0, 1], as lerobot returns decoded frames (the inverse of
    :func:`to_uint8_hwc`). The frame is copied (converted to float32 first), so read-only arrays are fine."""
    return torch.from_numpy(np.asarray(image).astype(np.float32)).permute(2, 0, 1).div_(255.0)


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

"""The sensor pipeline as a lerobot processor step: raw sensor frames in an observation -> the policy's sensor
images, as the first step of every OmniVLA policy's saved preprocessor.

With it, lerobot's own API alone (``make_pre_post_processors(config, pretrained_path=<policy folder>)``
and the policy class) acts on what a robot provides, RGB, raw sensor frames (``observation.sensors.<name>``,
in the drivers' native formats), state and task, as :class:`omnivla.inference.OmniVLAPolicy` does: both read
the raw frames with :func:`raw_frames` and render with the checkpoint's :class:`SensorPipeline`. A batch that
already holds the sensor images (training samples, ``OmniVLAPolicy``'s own batches) passes through
unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.processor import ProcessorStep, ProcessorStepRegistry, TransitionKey

from omnivla.backbones.base import SensorMismatchError
from omnivla.perception.pipeline import IMAGE_KEY_PREFIX, SensorPipeline
from omnivla.perception.samples import SAMPLE_ONLY_PREFIXES, to_float_chw, to_uint8_hwc
from omnivla.sensors.base import RAW_KEY_PREFIX

STEP_NAME = "omnivla_sensor_images"
MISSING_SENSOR = ("error", "blank")


def pipeline_of(spec: Mapping[str, Any], **live: Any) -> SensorPipeline:
    """The sensor pipeline a checkpoint recorded (``config.omnivla_pipeline``)."""
    if not spec or "sensor" not in spec:
        raise ValueError("the checkpoint carries no sensor pipeline config (omnivla_pipeline)")
    return SensorPipeline.from_config(
        spec["sensor"], spec["representation"], spec["segmenter"], spec["prompter"], spec["rgb_key"], **live
    )


def raw_frames(
    pipeline: SensorPipeline, observation: Mapping[str, Any], missing_sensor: str
) -> tuple[dict[str, np.ndarray], list[str]]:
    """Each sensor's raw frame from ``observation``, as the drivers deliver it or as datasets store it
    (:meth:`SensorPlugin.as_native`), in the plugin's native format; and the sensors it lacks (an error naming
    both lists unless ``missing_sensor='blank'``)."""
    expected = sorted(pipeline.sensors)
    provided = sorted(k[len(RAW_KEY_PREFIX) :] for k in observation if k.startswith(RAW_KEY_PREFIX))
    missing = [s for s in expected if s not in provided]
    if missing and missing_sensor == "error":
        raise SensorMismatchError(
            f"the checkpoint was trained with sensors {expected}; the observation provides {provided} "
            f"(missing: {missing}; set missing_sensor='blank' to act without them)"
        )
    sensors = pipeline.sensors
    raw = {s: sensors[s].as_native(observation[RAW_KEY_PREFIX + s]) for s in expected if s not in missing}
    return raw, missing


@ProcessorStepRegistry.register(STEP_NAME)
class SensorImagesProcessorStep(ProcessorStep):
    """Renders ``observation.images.<sensor>`` from ``observation.sensors.<sensor>``; drops the raw streams.

    Accepts lerobot's inference observations (``prepare_observation_for_inference``: float CHW images in
    [0, 1] and every other array as a tensor, with a batch dimension) and unbatched ones. The pipeline (its
    segmenter and prompter) is built on the first observation that needs it.
    """

    def __init__(self, pipeline: dict[str, Any], missing_sensor: str = "error") -> None:
        if missing_sensor not in MISSING_SENSOR:
            raise ValueError(f"missing_sensor must be one of {MISSING_SENSOR}, got '{missing_sensor}'")
        self.pipeline_spec = dict(pipeline)
        self.missing_sensor = missing_sensor
        self._pipeline: SensorPipeline | None = None
        #: what the last observation needed, e.g. {"blank_sensors": ["mmwave"]}
        self.last_flags: dict[str, list[str]] = {}

    @property
    def pipeline(self) -> SensorPipeline:
        if self._pipeline is None:
            self._pipeline = pipeline_of(self.pipeline_spec)
        return self._pipeline

    def get_config(self) -> dict[str, Any]:
        return {"pipeline": self.pipeline_spec, "missing_sensor": self.missing_sensor}

    def reset(self) -> None:
        """Episode boundary: a segmenter that tracks masks starts over."""
        if self._pipeline is not None:
            self._pipeline.reset()

    def close(self) -> None:
        close = getattr(self._pipeline.prompter if self._pipeline else None, "close", None)
        if close is not None:
            close()

    def __call__(self, transition):
        observation = transition.get(TransitionKey.OBSERVATION)
        if not isinstance(observation, dict) or not any(k.startswith(RAW_KEY_PREFIX) for k in observation):
            return transition  # images already rendered (training samples, OmniVLAPolicy) or nothing to do
        task = (transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).get("task", "")
        transition = dict(transition)
        transition[TransitionKey.OBSERVATION] = self.render(observation, task)
        return transition

    def render(self, observation: dict[str, Any], task: str | list[str]) -> dict[str, Any]:
        pipeline = self.pipeline
        rgb = observation[pipeline.rgb_key]
        batched = isinstance(rgb, torch.Tensor) and rgb.ndim == 4
        rows = range(rgb.shape[0]) if batched else [None]
        tasks = task if isinstance(task, list) else [task] * len(rows)
        images: dict[str, list[torch.Tensor]] = {}
        for row, row_task in zip(rows, tasks, strict=True):
            frame = {k: _numpy(v if row is None else v[row]) for k, v in observation.items() if _is_array(v)}
            frame[pipeline.rgb_key] = _uint8_rgb(rgb if row is None else rgb[row], pipeline.rgb_key)
            raw, missing = raw_frames(pipeline, frame, self.missing_sensor)
            self.last_flags = {"blank_sensors": missing} if missing else {}
            for name, image in pipeline.images(frame[pipeline.rgb_key], raw, str(row_task), frame).items():
                images.setdefault(name, []).append(to_float_chw(image))
        out = {k: v for k, v in observation.items() if not k.startswith(SAMPLE_ONLY_PREFIXES)}
        device = rgb.device if isinstance(rgb, torch.Tensor) else None
        for name, tensors in images.items():
            image = torch.stack(tensors) if batched else tensors[0]
            out[IMAGE_KEY_PREFIX + name] = image.to(device) if device is not None else image
        return out

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        """Raw sensor streams out, one image per sensor (the RGB frame's shape) in."""
        observation = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        rgb = observation.get(self.pipeline_spec.get("rgb_key", ""))
        for key in [k for k in observation if k.startswith(SAMPLE_ONLY_PREFIXES)]:
            observation.pop(key)
        if rgb is not None and self.pipeline_spec.get("representation", {}).get("mode") != "rgb":
            for name in self.pipeline_spec.get("sensor", {}):
                observation[IMAGE_KEY_PREFIX + name] = rgb
        return {**features, PipelineFeatureType.OBSERVATION: observation}


def _is_array(value: Any) -> bool:
    return isinstance(value, torch.Tensor | np.ndarray)


def _numpy(value: Any) -> np.ndarray:
    return value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)


def _uint8_rgb(image: Any, key: str) -> np.ndarray:
    """lerobot's float CHW [0, 1] frame (exact for frames that were uint8) or a uint8 HWC frame."""
    if isinstance(image, torch.Tensor) and image.is_floating_point():
        return to_uint8_hwc(image.detach().cpu())
    array = _numpy(image)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"'{key}' must be a uint8 (H, W, 3) RGB frame, got {array.dtype} {array.shape}")
    return array


def with_sensor_images(processors: tuple, config) -> tuple:
    """A backbone's lerobot (pre, post) processors with the sensor step first in the preprocessor."""
    import dataclasses

    pre, post = processors
    if not getattr(config, "omnivla_pipeline", None) or "sensor" not in config.omnivla_pipeline:
        return pre, post  # a config made without a pipeline (tests of the bare backbone)
    step = SensorImagesProcessorStep(config.omnivla_pipeline)
    return dataclasses.replace(pre, steps=[step, *pre.steps]), post

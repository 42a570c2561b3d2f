"""The sensor pipeline as one object: raw sensor frames + RGB -> the images the policy sees.

Training (on the fly from a dataset), precompute and live inference all call :meth:`SensorPipeline.images`,
so the pixels a policy was trained on are the pixels it acts on.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from omnivla.perception.representation import MODES, compose
from omnivla.perception.segmenter import Prompter, Segmenter
from omnivla.registry import PROMPTERS, SEGMENTERS, SENSORS
from omnivla.sensors.base import SensorPlugin

IMAGE_KEY_PREFIX = "observation.images."


def build_plugin(registry, option: Mapping[str, Any], where: str):
    """Build a plugin from a config option ``{plugin: name, **params}``; ``where`` names the config key."""
    params = dict(option)
    if "plugin" not in params:
        raise KeyError(f"config '{where}' has no 'plugin' key naming the {registry.kind} plugin to build")
    return registry.build(params.pop("plugin"), **params)


@dataclass
class SensorPipeline:
    sensors: dict[str, SensorPlugin]
    mode: str
    segmenter: Segmenter
    prompter: Prompter
    alpha: float | dict[str, float]
    rgb_key: str

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"representation.mode must be one of {MODES}, got '{self.mode}'")

    @classmethod
    def from_config(cls, sensor_cfg, representation_cfg, segmenter_cfg, prompter_cfg, rgb_key: str):
        sensors = {
            name: build_plugin(SENSORS, option, f"sensor.{name}")
            for name, option in (sensor_cfg or {}).items()
        }
        return cls(
            sensors=sensors,
            mode=representation_cfg["mode"],
            segmenter=build_plugin(SEGMENTERS, segmenter_cfg, "segmenter"),
            prompter=build_plugin(PROMPTERS, prompter_cfg, "prompter"),
            alpha=representation_cfg.get("alpha", 1.0),
            rgb_key=rgb_key,
        )

    @property
    def sensor_image_keys(self) -> list[str]:
        """Policy image keys of the sensor images (none for the rgb representation)."""
        return [] if self.mode == "rgb" else [IMAGE_KEY_PREFIX + name for name in self.sensors]

    @property
    def raw_keys(self) -> dict[str, str]:
        return {name: s.raw_key for name, s in self.sensors.items()}

    def images(
        self, rgb: np.ndarray, raw: Mapping[str, np.ndarray], task: str, observation: Mapping | None = None
    ) -> dict[str, np.ndarray]:
        """uint8 (H, W, 3) image per sensor for this representation (empty for ``rgb``)."""
        if self.mode == "rgb":
            return {}
        hw = rgb.shape[:2]
        sensor_images = {name: s.image(raw[name], hw) for name, s in self.sensors.items()}
        masks = {}
        if self.mode == "masked":
            for name in self.sensors:
                phrases = self.prompter.phrases(task, rgb, name)
                masks[name] = self.segmenter.segment(rgb, phrases, observation)
        return compose(self.mode, rgb, sensor_images, masks, self.alpha)

    def transform_sample(self, sample: dict[str, Any]) -> dict[str, Any]:
        """A LeRobotDataset sample (torch, images float CHW in [0, 1]) -> the same with sensor images.

        Raw sensor streams and label maps are dropped: the policy sees images, state and language only.
        """
        rgb = _to_uint8_hwc(sample[self.rgb_key])
        raw = {name: s.from_storage(np.asarray(sample[s.raw_key])) for name, s in self.sensors.items()}
        observation = {
            k: np.asarray(v) for k, v in sample.items() if isinstance(v, torch.Tensor | np.ndarray)
        }
        images = self.images(rgb, raw, sample.get("task", ""), observation)
        out = {
            k: v
            for k, v in sample.items()
            if not k.startswith(("observation.sensors.", "observation.object"))
        }
        for name, image in images.items():
            out[IMAGE_KEY_PREFIX + name] = torch.from_numpy(image).permute(2, 0, 1).float().div_(255.0)
        return out


def _to_uint8_hwc(image: torch.Tensor) -> np.ndarray:
    """Float CHW [0, 1] (lerobot's decoded frames) -> uint8 HWC, exact for frames stored as uint8."""
    if image.ndim == 4:  # (T, C, H, W) with a single observation step
        image = image[-1]
    return (image.permute(1, 2, 0).clamp(0, 1) * 255.0).round().to(torch.uint8).numpy()

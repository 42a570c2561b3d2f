"""OmniVLA-SmolVLA config: lerobot's SmolVLAConfig plus the sensor image keys and the sensor pipeline that
produced them. lerobot finds the policy class (``modeling_omnivla_smolvla.OmniVLASmolVLAPolicy``) and the
processor factory (``processor_omnivla_smolvla.make_omnivla_smolvla_pre_post_processors``) from this module's
name, as for its own policies."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig

import omnivla.backbones.sensor_step  # noqa: F401  (registers the sensor step a saved preprocessor names)
from omnivla_plugins.backbones.smolvla import POLICY_TYPE


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class OmniVLASmolVLAConfig(SmolVLAConfig):
    """SmolVLA config plus the sensor image keys and the sensor pipeline that produced them."""

    # Image keys (subset of input_features) that are sensor images; each gets its own projector.
    sensor_image_keys: list[str] = field(default_factory=list)
    # The whole sensor pipeline's config (sensors, calibration, colormaps, representation, segmenter).
    omnivla_pipeline: dict[str, Any] = field(default_factory=dict)
    # Sizes of a tiny random VLM to (re)build offline at vlm_model_name; None for a real VLM.
    tiny_vlm: dict[str, int] | None = None
    # The paper freezes only the vision encoder; lerobot's SmolVLA default freezes the whole VLM.
    freeze_vision_encoder: bool = True
    train_expert_only: bool = False
    # lerobot's SmolVLA freezes the VLM's last layer (its output feeds nothing: a DDP workaround), yet that
    # layer's key/value projections, after its input norm, are what the action expert's last layer reads of
    # the images and the language. True trains those three: a random VLM's (the tiny one) must learn, as its
    # encoder does; a pretrained VLM keeps lerobot's freezing (False).
    train_last_vlm_kv: bool = False
    # Flow-matching times t ~ Beta(alpha, beta) * 0.999 + 0.001 (t = 1: noise, 0: actions). lerobot's SmolVLA
    # hard-codes Beta(1.5, 1.0); its Pi0 config names the same two fields, which set them here.
    time_sampling_beta_alpha: float = 1.5
    time_sampling_beta_beta: float = 1.0
    # Noisy copies of each sample's action chunk per training step (each its own noise and time), all read
    # the prefix (images, language, state) computed once: more of the flow's input space per observation.
    # On bench/mixture.py's choice between two identical blobs 8 copies land 31% of samples on a blob (1:
    # 4%); VLA-RGB on the benchmark did not gain (docs/RESULTS.md, "VLA-RGB: what was tried"). 1 is lerobot's
    # forward.
    noise_samples_per_observation: int = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.prefix_length > 0:
            raise ValueError(f"{POLICY_TYPE} does not support prefix_length > 0 (prefix padding)")
        if self.noise_samples_per_observation < 1:
            raise ValueError(
                f"noise_samples_per_observation must be at least 1, got {self.noise_samples_per_observation}"
            )
        if self.noise_samples_per_observation > 1 and not self.use_cache:
            raise ValueError(
                "noise_samples_per_observation > 1 reads the prefix from its cache: set use_cache=true"
            )

"""OmniVLA-Pi0 config: lerobot's PI0Config plus the sensor image keys, the sensor pipeline and an optional
tiny architecture. lerobot finds the policy class (``modeling_omnivla_pi0.OmniVLAPi0Policy``) and the
processor factory (``processor_omnivla_pi0.make_omnivla_pi0_pre_post_processors``) from this module's name,
as for its own policies."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.pi0.configuration_pi0 import PI0Config

import omnivla.backbones.sensor_step  # noqa: F401  (registers the sensor step a saved preprocessor names)
from omnivla_plugins.backbones.pi0 import PALIGEMMA_TOKENIZER, POLICY_TYPE


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class OmniVLAPi0Config(PI0Config):
    """Pi0 config plus the sensor image keys, the sensor pipeline and an optional tiny architecture."""

    sensor_image_keys: list[str] = field(default_factory=list)
    omnivla_pipeline: dict[str, Any] = field(default_factory=dict)
    tiny_gemma: dict[str, int] | None = None
    tokenizer_name: str = PALIGEMMA_TOKENIZER
    # The paper freezes the vision encoder (lerobot's Pi0 default leaves it trainable).
    freeze_vision_encoder: bool = True
    # lerobot 0.6.1's Pi0 loss averages over padded steps past the episode end; mask them (False: lerobot's).
    mask_padded_actions: bool = True

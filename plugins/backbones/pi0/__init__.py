"""Pi0 backbone plugin: registration and build settings. Config, model and processors follow lerobot's
layout, ``configuration_omnivla_pi0``, ``modeling_omnivla_pi0`` and
``processor_omnivla_pi0``, so lerobot finds the policy class and processors by its naming convention.

Importing this package is cheap: lerobot's Pi0 is imported when a policy is first built or loaded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omnivla.backbones.base import BackbonePlugin, checkpoint_fields, resolve_pretrained
from omnivla.backbones.tiny_assets import write_tiny_tokenizer
from omnivla.paths import optional_user_path
from omnivla.registry import BACKBONES

PALIGEMMA_TOKENIZER = "google/paligemma-3b-pt-224"
POLICY_TYPE = "omnivla_pi0"


@dataclass(frozen=True)
class TinyPi0Spec:
    """Sizes of a tiny PaliGemma + Gemma expert; the two share heads and head_dim as Pi0 requires."""

    image_size: int = 64
    patch_size: int = 16
    vision_hidden: int = 32
    vision_layers: int = 1
    vision_heads: int = 2
    width: int = 64
    expert_width: int = 48
    depth: int = 2
    num_heads: int = 8  # lerobot's Pi0 attention hard-codes 8 query heads
    head_dim: int = 8
    kv_heads: int = 1  # Pi0 (Gemma 2B and 300M) shares one key/value head among the 8 query heads
    vocab_size: int = 400


@BACKBONES.register("pi0")
class Pi0Backbone(BackbonePlugin):
    """Builds OmniVLA-Pi0: tiny random offline by default, ``lerobot/pi0_base`` with ``pretrained``."""

    policy_type = POLICY_TYPE
    default_hub_id = "lerobot/pi0_base"
    tuple_fields = ("image_resolution",)
    lora_parts = ("language_model", "gemma_expert")

    def __init__(self, tokenizer: str | None = None, **common: Any) -> None:
        super().__init__(**common)
        self.tokenizer = optional_user_path(tokenizer, "backbone.tokenizer")

    def preflight(self) -> None:
        if self.pretrained:
            resolve_pretrained(self.pretrained, "Pi0 policy")
            # the tokenizer is loaded only after the 3B model is built: check it now, not minutes later
            resolve_pretrained(self._pretrained_tokenizer(), "PaliGemma tokenizer (backbone.tokenizer)")

    def _pretrained_tokenizer(self) -> str:
        """backbone.tokenizer, else the checkpoint's own, else PaliGemma's."""
        from lerobot.configs.policies import PreTrainedConfig

        if self.tokenizer:
            return self.tokenizer
        self.config_class()  # registers the policy types a checkpoint's config.json may name
        return getattr(PreTrainedConfig.from_pretrained(self.pretrained), "tokenizer_name", None) or (
            PALIGEMMA_TOKENIZER
        )

    def config_class(self) -> type:
        from .configuration_omnivla_pi0 import OmniVLAPi0Config

        return OmniVLAPi0Config

    def backbone_fields(self, sensor_image_keys: list[str]) -> dict[str, Any]:
        if self.pretrained:
            fields = checkpoint_fields(self.pretrained, sensor_image_keys)
            fields["tokenizer_name"] = self._pretrained_tokenizer()
            return fields
        if self.tiny is not None:
            spec = TinyPi0Spec(**self.tiny)
            folder = Path(self.assets_dir).resolve() / f"tiny_tokenizer_{spec.vocab_size}"
            return {
                "tokenizer_name": str(write_tiny_tokenizer(folder, spec.vocab_size)),
                "tiny_gemma": dict(self.tiny),
                "image_resolution": (spec.image_size, spec.image_size),
                # random weights: the paper freezes a *pretrained* encoder; a random one must learn
                "freeze_vision_encoder": False,
            }
        # gemma_2b + gemma_300m from scratch
        tokenizer = resolve_pretrained(self.tokenizer or PALIGEMMA_TOKENIZER, "PaliGemma tokenizer")
        return {"tokenizer_name": tokenizer}

    def policy_class(self) -> type:
        from .modeling_omnivla_pi0 import OmniVLAPi0Policy

        return OmniVLAPi0Policy

    def make_processors(self, config, dataset_stats):
        from .processor_omnivla_pi0 import make_omnivla_pi0_pre_post_processors

        return make_omnivla_pi0_pre_post_processors(config, dataset_stats=dataset_stats)

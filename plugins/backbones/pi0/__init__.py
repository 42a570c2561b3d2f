"""Pi0 backbone plugin (registration and config only; the lerobot model lives in ``.modeling``).

Importing this package is cheap: lerobot's Pi0 is imported when a policy is first built or loaded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omnivla.backbones.base import BackbonePlugin, resolve_pretrained
from omnivla.backbones.tiny_assets import write_tiny_tokenizer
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
    vocab_size: int = 400


@BACKBONES.register("pi0")
class Pi0Backbone(BackbonePlugin):
    """Builds OmniVLA-Pi0: tiny random offline by default, ``lerobot/pi0_base`` with ``pretrained``."""

    policy_type = POLICY_TYPE

    def __init__(
        self,
        pretrained: str | None = None,
        hub_id: str = "lerobot/pi0_base",
        tokenizer: str = PALIGEMMA_TOKENIZER,
        tiny: dict[str, int] | None = None,
        assets_dir: str = "data/models",
        policy: dict[str, Any] | None = None,
    ) -> None:
        self.pretrained = pretrained
        self.hub_id = hub_id  # what preset=paper sets `pretrained` to
        self.tokenizer = tokenizer
        self.tiny = tiny
        self.assets_dir = assets_dir
        self.policy_overrides = dict(policy or {})

    def preflight(self) -> None:
        if self.pretrained:
            resolve_pretrained(self.pretrained, "Pi0 policy")
            resolve_pretrained(self.tokenizer, "PaliGemma tokenizer")

    def make_config(self, input_features, output_features, sensor_image_keys, pipeline, device):
        overrides = dict(self.policy_overrides)
        tiny = None
        if self.pretrained:
            self.preflight()
            tokenizer = self.tokenizer
        elif self.tiny is not None:
            spec = TinyPi0Spec(**self.tiny)
            folder = Path(self.assets_dir).expanduser().resolve() / f"tiny_tokenizer_{spec.vocab_size}"
            tokenizer = str(write_tiny_tokenizer(folder, spec.vocab_size))
            tiny = dict(self.tiny)
            overrides.setdefault("image_resolution", (spec.image_size, spec.image_size))
        else:
            tokenizer = resolve_pretrained(self.tokenizer, "PaliGemma tokenizer")
        if "image_resolution" in overrides:
            overrides["image_resolution"] = tuple(overrides["image_resolution"])
        from .modeling import OmniVLAPi0Config

        return OmniVLAPi0Config(
            input_features=input_features,
            output_features=output_features,
            sensor_image_keys=list(sensor_image_keys),
            omnivla_pipeline=pipeline,
            tiny_gemma=tiny,
            tokenizer_name=tokenizer,
            device=device,
            pretrained_path=self.pretrained,
            push_to_hub=False,
            **overrides,
        )

    def policy_class(self) -> type:
        from .modeling import OmniVLAPi0Policy

        return OmniVLAPi0Policy

    def make_processors(self, config, dataset_stats):
        from .modeling import make_omnivla_pi0_processors

        return make_omnivla_pi0_processors(config, dataset_stats=dataset_stats)


__all__ = ["GemmaConfig", "get_gemma_config"]

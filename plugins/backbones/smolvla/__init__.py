"""SmolVLA backbone plugin: registration and build settings. Config, model and processors follow lerobot's
layout, ``configuration_omnivla_smolvla``,
``modeling_omnivla_smolvla`` and ``processor_omnivla_smolvla``, so lerobot finds the policy class and
processors by its naming convention.

Importing this package is cheap: lerobot's SmolVLA is imported when a policy is first built or loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omnivla.backbones.base import BackbonePlugin, checkpoint_fields, resolve_pretrained
from omnivla.backbones.tiny_assets import TinyVLMSpec, write_tiny_smolvlm
from omnivla.paths import optional_user_path
from omnivla.registry import BACKBONES

POLICY_TYPE = "omnivla_smolvla"
DEFAULT_VLM = "HuggingFaceTB/SmolVLM2-500M-Video-Instruct"


@BACKBONES.register("smolvla")
class SmolVLABackbone(BackbonePlugin):
    """Builds OmniVLA-SmolVLA: tiny random offline by default; ``pretrained`` loads e.g. smolvla_base."""

    policy_type = POLICY_TYPE
    default_hub_id = "lerobot/smolvla_base"
    tuple_fields = ("resize_imgs_with_padding",)
    lora_parts = ("text_model", "lm_expert")

    def __init__(self, vlm_model_name: str | None = None, **common: Any) -> None:
        super().__init__(**common)
        self.vlm_model_name = optional_user_path(vlm_model_name, "backbone.vlm_model_name")

    def preflight(self) -> None:
        if self.pretrained:
            resolve_pretrained(self.pretrained, "SmolVLA policy")
            if self.vlm_model_name:
                resolve_pretrained(self.vlm_model_name, "SmolVLM")

    def config_class(self) -> type:
        from .configuration_omnivla_smolvla import OmniVLASmolVLAConfig

        return OmniVLASmolVLAConfig

    def backbone_fields(self, sensor_image_keys: list[str]) -> dict[str, Any]:
        if self.pretrained:
            fields = checkpoint_fields(self.pretrained, sensor_image_keys)
            fields["load_vlm_weights"] = False  # every weight, the VLM's included, comes from the checkpoint
            fields["vlm_model_name"] = self.vlm_model_name or fields.get("vlm_model_name") or DEFAULT_VLM
            return fields
        if self.tiny is not None:
            spec = TinyVLMSpec(**self.tiny)
            vlm = str(Path(self.assets_dir).resolve() / f"tiny_smolvlm_{_spec_tag(spec)}")
            write_tiny_smolvlm(vlm, spec)
            return {
                "vlm_model_name": vlm,
                "tiny_vlm": dict(self.tiny),
                "resize_imgs_with_padding": (spec.image_size, spec.image_size),
                "num_vlm_layers": spec.text_layers,
                # random weights: the paper freezes a *pretrained* encoder; a random one must learn, and so
                # must the random key/values of the VLM's last layer that the action expert reads
                "freeze_vision_encoder": False,
                "train_last_vlm_kv": True,
            }
        # a real SmolVLM, new action expert
        vlm = resolve_pretrained(self.vlm_model_name or DEFAULT_VLM, "SmolVLM")
        return {"vlm_model_name": vlm, "load_vlm_weights": True}

    def policy_class(self) -> type:
        from .modeling_omnivla_smolvla import OmniVLASmolVLAPolicy

        return OmniVLASmolVLAPolicy

    def make_processors(self, config, dataset_stats):
        from .processor_omnivla_smolvla import make_omnivla_smolvla_pre_post_processors

        return make_omnivla_smolvla_pre_post_processors(config, dataset_stats=dataset_stats)


def _spec_tag(spec: TinyVLMSpec) -> str:
    import hashlib
    import json
    from dataclasses import asdict

    return hashlib.sha1(json.dumps(asdict(spec), sort_keys=True).encode()).hexdigest()[:8]

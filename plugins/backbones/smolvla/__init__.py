"""SmolVLA backbone plugin (registration and config only; the lerobot model lives in ``.modeling``).

Importing this package is cheap: lerobot's SmolVLA is imported when a policy is first built or loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omnivla.backbones.base import BackbonePlugin, resolve_pretrained
from omnivla.backbones.tiny_assets import TinyVLMSpec, write_tiny_smolvlm
from omnivla.registry import BACKBONES

POLICY_TYPE = "omnivla_smolvla"


@BACKBONES.register("smolvla")
class SmolVLABackbone(BackbonePlugin):
    """Builds OmniVLA-SmolVLA: tiny random offline by default; ``pretrained`` loads e.g. smolvla_base."""

    policy_type = POLICY_TYPE

    def __init__(
        self,
        pretrained: str | None = None,
        hub_id: str = "lerobot/smolvla_base",
        vlm_model_name: str = "HuggingFaceTB/SmolVLM2-500M-Video-Instruct",
        tiny: dict[str, int] | None = None,
        assets_dir: str = "data/models",
        policy: dict[str, Any] | None = None,
    ) -> None:
        self.pretrained = pretrained
        self.hub_id = hub_id  # what preset=paper sets `pretrained` to
        self.vlm_model_name = vlm_model_name
        self.tiny = tiny
        self.assets_dir = assets_dir
        self.policy_overrides = dict(policy or {})

    def preflight(self) -> None:
        if self.pretrained:
            resolve_pretrained(self.pretrained, "SmolVLA policy")
            resolve_pretrained(self.vlm_model_name, "SmolVLM")

    def make_config(self, input_features, output_features, sensor_image_keys, pipeline, device):
        overrides = dict(self.policy_overrides)
        if self.pretrained:
            self.preflight()
            vlm, tiny = self.vlm_model_name, None
            overrides.setdefault("load_vlm_weights", True)
        elif self.tiny is not None:
            spec = TinyVLMSpec(**self.tiny)
            vlm = str(Path(self.assets_dir).expanduser().resolve() / f"tiny_smolvlm_{_spec_tag(spec)}")
            write_tiny_smolvlm(vlm, spec)
            tiny = dict(self.tiny)
            overrides.setdefault("resize_imgs_with_padding", (spec.image_size, spec.image_size))
            overrides.setdefault("num_vlm_layers", spec.text_layers)
        else:
            vlm, tiny = resolve_pretrained(self.vlm_model_name, "SmolVLM"), None
        if "resize_imgs_with_padding" in overrides:
            overrides["resize_imgs_with_padding"] = tuple(overrides["resize_imgs_with_padding"])
        from .modeling import OmniVLASmolVLAConfig

        return OmniVLASmolVLAConfig(
            input_features=input_features,
            output_features=output_features,
            sensor_image_keys=list(sensor_image_keys),
            omnivla_pipeline=pipeline,
            vlm_model_name=vlm,
            tiny_vlm=tiny,
            device=device,
            pretrained_path=self.pretrained,
            push_to_hub=False,
            **overrides,
        )

    def policy_class(self) -> type:
        from .modeling import OmniVLASmolVLAPolicy

        return OmniVLASmolVLAPolicy

    def make_processors(self, config, dataset_stats):
        from lerobot.policies.smolvla.processor_smolvla import make_smolvla_pre_post_processors

        return make_smolvla_pre_post_processors(config, dataset_stats=dataset_stats)


def _spec_tag(spec: TinyVLMSpec) -> str:
    import hashlib
    import json
    from dataclasses import asdict

    return hashlib.sha1(json.dumps(asdict(spec), sort_keys=True).encode()).hexdigest()[:8]

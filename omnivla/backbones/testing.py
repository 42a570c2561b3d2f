"""Tiny OmniVLA policies built straight from features (no dataset): for tests, benchmarks and examples."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from omnivla.registry import BACKBONES, build_plugin

STATE_DIM = ACTION_DIM = 4
CHUNK = 5


def features(sensor_keys: list[str], camera_keys=("observation.images.top",), size: int = 64):
    inputs = {k: PolicyFeature(FeatureType.VISUAL, (3, size, size)) for k in [*sensor_keys, *camera_keys]}
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))}


def stats(keys_dims: dict[str, int]) -> dict:
    return {k: {"mean": torch.zeros(d), "std": torch.ones(d)} for k, d in keys_dims.items()}


def make_tiny(
    backbone: str,
    sensor_keys: list[str],
    assets: Path,
    camera_keys=("observation.images.top",),
    tiny: dict | None = None,
    **policy,
):
    """(plugin, policy, preprocessor, postprocessor) of a tiny random policy; ``tiny``: the architecture's
    sizes (default: the smallest), ``policy``: config overrides."""
    plugin = build_plugin(
        BACKBONES,
        {
            "plugin": backbone,
            "tiny": dict(tiny or {}),
            "assets_dir": str(assets),
            "policy": {"chunk_size": CHUNK, "n_action_steps": CHUNK, **policy},
        },
        "backbone",
    )
    inputs, outputs = features(sensor_keys, camera_keys)
    config = plugin.make_config(inputs, outputs, sensor_keys, {"sensor": {}}, "cpu")
    policy = plugin.build_policy(config)
    pre, post = plugin.make_processors(config, stats({"observation.state": STATE_DIM, "action": ACTION_DIM}))
    return plugin, policy, pre, post


def batch(image_keys: list[str], size: int = 64, batch_size: int = 2, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    out = {k: torch.rand(batch_size, 3, size, size, generator=g) for k in image_keys}
    out["observation.state"] = torch.rand(batch_size, STATE_DIM, generator=g)
    out["action"] = torch.rand(batch_size, CHUNK, ACTION_DIM, generator=g)
    out["task"] = ["pick up the cold can and put it in the bowl"] * batch_size
    return out


def vanilla_smolvla(like, camera_keys=("observation.images.top",), **overrides):
    """Plain lerobot SmolVLAPolicy with the same tiny VLM and sizes as the OmniVLA policy ``like``.

    ``overrides``: SmolVLAConfig fields, e.g. chunk_size; features default to ``camera_keys`` + state.
    """
    from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
    from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy

    c = like.config
    inputs, outputs = features([], camera_keys)
    fields = {
        "input_features": inputs,
        "output_features": outputs,
        "vlm_model_name": c.vlm_model_name,
        "resize_imgs_with_padding": c.resize_imgs_with_padding,
        "num_vlm_layers": c.num_vlm_layers,
        "chunk_size": c.chunk_size,
        "n_action_steps": c.n_action_steps,
        "freeze_vision_encoder": c.freeze_vision_encoder,
        "train_expert_only": c.train_expert_only,
        "device": "cpu",
    }
    return SmolVLAPolicy(SmolVLAConfig(**(fields | overrides)))

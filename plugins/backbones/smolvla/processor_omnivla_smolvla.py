"""OmniVLA-SmolVLA processors: SmolVLA's own (the sensor images are ordinary image features to them).
lerobot's ``make_pre_post_processors`` finds this factory by the policy type's naming convention."""

from __future__ import annotations

from lerobot.policies.smolvla.processor_smolvla import make_smolvla_pre_post_processors

from omnivla_plugins.backbones.smolvla.configuration_omnivla_smolvla import OmniVLASmolVLAConfig


def make_omnivla_smolvla_pre_post_processors(config: OmniVLASmolVLAConfig, dataset_stats=None):
    """lerobot's SmolVLA pre/post-processors for this config."""
    return make_smolvla_pre_post_processors(config, dataset_stats=dataset_stats)

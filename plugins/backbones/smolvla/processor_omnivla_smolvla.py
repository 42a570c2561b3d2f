"""OmniVLA-SmolVLA processors: the sensor step (raw sensor frames -> sensor images,
:mod:`omnivla.backbones.sensor_step`), then SmolVLA's own (the sensor images are ordinary image features to
them). lerobot's ``make_pre_post_processors`` finds this factory by the policy type's naming convention."""

from __future__ import annotations

from lerobot.policies.smolvla.processor_smolvla import make_smolvla_pre_post_processors

from omnivla.backbones.sensor_step import with_sensor_images
from omnivla_plugins.backbones.smolvla.configuration_omnivla_smolvla import OmniVLASmolVLAConfig


def make_omnivla_smolvla_pre_post_processors(config: OmniVLASmolVLAConfig, dataset_stats=None):
    """The sensor step, then lerobot's SmolVLA pre/post-processors for this config."""
    return with_sensor_images(make_smolvla_pre_post_processors(config, dataset_stats=dataset_stats), config)

"""OmniVLA-Pi0 processors: the sensor step (raw sensor frames -> sensor images,
:mod:`omnivla.backbones.sensor_step`), then lerobot's Pi0 pipelines with the tokenizer the config names (a
local tiny one offline). lerobot's ``make_pre_post_processors`` finds this factory by the policy type's
naming convention."""

from __future__ import annotations

from lerobot.policies.pi0.processor_pi0 import Pi0NewLineProcessor
from lerobot.processor import (
    AbsoluteActionsProcessorStep,
    RelativeActionsProcessorStep,
    TokenizerProcessorStep,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from omnivla.backbones.sensor_step import with_sensor_images
from omnivla_plugins.backbones.pi0.configuration_omnivla_pi0 import OmniVLAPi0Config


def make_omnivla_pi0_pre_post_processors(config: OmniVLAPi0Config, dataset_stats=None):
    """lerobot's Pi0 processors with the tokenizer taken from ``config.tokenizer_name``."""
    relative = RelativeActionsProcessorStep(
        enabled=config.use_relative_actions,
        exclude_joints=list(config.relative_exclude_joints or []),
        action_names=config.action_feature_names,
    )
    steps = make_default_policy_processor_steps(config, dataset_stats)
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        Pi0NewLineProcessor(),
        TokenizerProcessorStep(
            tokenizer_name=config.tokenizer_name,
            max_length=config.tokenizer_max_length,
            padding_side="right",
            padding="max_length",
        ),
        steps.to_device,
        relative,
        steps.normalize,
    ]
    output_steps = [
        steps.unnormalize,
        AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative),
        steps.to_cpu,
    ]
    pipelines = make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
    return with_sensor_images(pipelines, config)

"""What every backbone plugin provides, and the pieces SmolVLA and Pi0 share.

A backbone plugin turns (input features, output features, sensor image keys, dataset stats) into a lerobot
``PreTrainedPolicy`` plus its pre/post-processors. Sensor images get their own projector, a copy of the RGB
projector; RGB cameras keep the original one.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import os
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from omnivla.backbones.lora import LORA_MARK, LoraSettings, add_adapters
from omnivla.paths import optional_user_path, user_path

log = logging.getLogger(__name__)

#: the parameter report's row of LoRA adapter weights
ADAPTERS = "LoRA adapters"


class PretrainedUnavailableError(RuntimeError):
    """A pretrained id that is neither a local folder nor reachable on the model hub."""


def resolve_pretrained(name_or_path: str, what: str) -> str:
    """Fail fast, with instructions, when ``name_or_path`` cannot be loaded (no hub, no local copy)."""
    if os.path.isdir(name_or_path):
        return name_or_path
    from huggingface_hub import hf_hub_download

    try:
        hf_hub_download(name_or_path, "config.json", etag_timeout=5)
    except Exception as exc:
        offline = os.environ.get("HF_HUB_OFFLINE", "0") not in ("0", "", "false", "False")
        raise PretrainedUnavailableError(
            f"cannot load the pretrained {what} '{name_or_path}': it is not a local folder and the model hub "
            f"{'is disabled (HF_HUB_OFFLINE=1)' if offline else 'could not be reached'} "
            f"({type(exc).__name__}). Either download it where the hub is reachable "
            f"(`hf download {name_or_path} --local-dir DIR`) and pass the folder (e.g. "
            f"backbone.pretrained=DIR), or train offline from the tiny random backbone "
            f"(`python train.py`, backbone.pretrained=null)."
        ) from exc
    return name_or_path


class SensorMismatchError(ValueError):
    """A checkpoint trained with other sensor images than the config or the observation provides."""


# Fields that describe this run rather than the pretrained model: never taken from a checkpoint's config.
RUN_FIELDS = frozenset(
    {
        "input_features",
        "output_features",
        "device",
        "pretrained_path",
        "pretrained_revision",
        "push_to_hub",
        "repo_id",
        "sensor_image_keys",
        "omnivla_pipeline",
        # the paper's freezing applies unless the run's own policy overrides say otherwise
        "freeze_vision_encoder",
        "train_expert_only",
        "train_last_vlm_kv",
    }
)


def checkpoint_fields(path: str, sensor_image_keys: list[str]) -> dict[str, Any]:
    """The pretrained policy's config fields to start from (architecture, chunking, optimiser presets).

    An OmniVLA checkpoint trained with sensor images must be used with the same ones; an RGB-only
    checkpoint (smolvla_base, pi0_base, or OmniVLA with representation=rgb) accepts any sensors.
    """
    from lerobot.configs.policies import PreTrainedConfig

    config = PreTrainedConfig.from_pretrained(path)
    trained = list(getattr(config, "sensor_image_keys", None) or [])
    if trained and sorted(trained) != sorted(sensor_image_keys):
        raise SensorMismatchError(
            f"checkpoint '{path}' was trained with sensor images {trained}, but the config provides "
            f"{list(sensor_image_keys)}; use the same sensors and representation, or start from an RGB-only "
            f"checkpoint"
        )
    return {
        f.name: getattr(config, f.name)
        for f in dataclasses.fields(config)
        if f.init and f.name not in RUN_FIELDS
    }


def make_sensor_projectors(rgb_projector: nn.Module, sensor_keys: list[str]) -> nn.ModuleDict:
    """One trainable copy of the RGB projector per sensor image key (paper III-C initialisation)."""
    projectors = nn.ModuleDict()
    for key in sensor_keys:
        proj = copy.deepcopy(rgb_projector)
        for p in proj.parameters():
            p.requires_grad = True
        projectors[projector_name(key)] = proj
    return projectors


def projector_name(image_key: str) -> str:
    """ModuleDict keys cannot contain dots: ``observation.images.thermal`` -> ``thermal``."""
    return image_key.rsplit(".", 1)[-1]


def copy_missing_projectors(
    projectors: nn.ModuleDict, rgb_projector: nn.Module, missing_keys: list[str], prefix: str
) -> list[str]:
    """After loading pretrained RGB-only weights, re-initialise sensor projectors the checkpoint lacked.

    Only a projector none of whose tensors the checkpoint has is copied; one the checkpoint did contain (an
    OmniVLA checkpoint) keeps its trained weights, and a partly present one stays in ``missing_keys``.
    """
    missing = set(missing_keys)
    copied = []
    for name, proj in projectors.items():
        if all(f"{prefix}{name}.{k}" in missing for k in proj.state_dict()):
            proj.load_state_dict(rgb_projector.state_dict())
            copied.append(name)
    return copied


def parameter_report(policy: nn.Module) -> dict[str, dict[str, int]]:
    """Trainable and total parameter counts per part (vision encoder, projectors, LLM, expert, all).

    Parts come from the policy's ``parameter_groups`` (name fragments); the rest is counted as "other".
    """
    groups: dict[str, tuple[str, ...]] = {ADAPTERS: (LORA_MARK,), **getattr(policy, "parameter_groups", {})}
    report = {name: {"trainable": 0, "total": 0} for name in [*groups, "other", "all"]}
    for param_name, param in policy.named_parameters():
        part = next((g for g, frags in groups.items() if any(f in param_name for f in frags)), "other")
        for key in (part, "all"):
            report[key]["total"] += param.numel()
            report[key]["trainable"] += param.numel() if param.requires_grad else 0
    return {k: v for k, v in report.items() if v["total"] or k == "all"}


def format_parameter_report(report: dict[str, dict[str, int]], notes: Sequence[str] = ()) -> str:
    """The report as a table, then ``notes`` (a policy's ``parameter_notes``: what the counts hide)."""
    lines = [f"{'part':<18}{'trainable':>14}{'total':>14}"]
    lines += [f"{name:<18}{c['trainable']:>14,}{c['total']:>14,}" for name, c in report.items()]
    return "\n".join([*lines, *(f"note: {n}" for n in notes)])


class BackbonePlugin(ABC):
    """Builds a lerobot policy for OmniVLA. Subclasses register with ``@BACKBONES.register(name)``.

    Subclasses name their lerobot config (``config_class``) and the fields only they set
    (``backbone_fields``); ``make_config`` adds the policy overrides and the run's features.
    """

    registry_name: str
    #: lerobot policy type (config.json "type") of the policies this plugin builds
    policy_type: str
    #: the lerobot checkpoint ``preset=paper`` sets ``pretrained`` to
    default_hub_id: str
    #: config fields that are pairs (YAML and the CLI give lists, lerobot's configs take tuples)
    tuple_fields: tuple[str, ...] = ()
    #: module-name fragments of the parts LoRA adapts (the language model and the action expert)
    lora_parts: tuple[str, ...] = ()

    def __init__(
        self,
        pretrained: str | None = None,
        hub_id: str | None = None,
        tiny: dict[str, int] | None = None,
        assets_dir: str = "data/models",
        policy: dict[str, Any] | None = None,
        strict_load: bool = True,
        tiny_policy: dict[str, Any] | None = None,
        lora: dict[str, Any] | None = None,
        tiny_batch_size: int | None = None,
    ) -> None:
        self.pretrained = optional_user_path(pretrained, "backbone.pretrained")
        #: a pretrained checkpoint must fit tensor by tensor (False: load anyway, logging what did not fit)
        self.strict_load = bool(strict_load)
        self.hub_id = self.default_hub_id if hub_id is None else hub_id
        self.tiny = tiny
        self.assets_dir = user_path(assets_dir, "backbone.assets_dir")
        #: config fields set by the user (None: keep the checkpoint's, the tiny schedule's or lerobot's)
        self.policy_overrides = {k: v for k, v in (policy or {}).items() if v is not None}
        #: the tiny backbone's CPU-scale schedule, applied under ``tiny`` only (never to pretrained weights)
        self.tiny_policy = dict(tiny_policy or {})
        #: the batch preset=tiny trains the tiny backbone with: that preset's train.batch_size reads it from
        #: the backbone config (32 where a backbone config has none); accepted here so that config builds
        self.tiny_batch_size = tiny_batch_size
        self.lora = LoraSettings.from_config(lora)

    def preflight(self) -> None:
        """Fail within seconds, with instructions, when pretrained weights cannot be reached.

        Callers run it once before ``make_config`` (``train.build`` does); ``make_config`` does not repeat it.
        """
        if self.pretrained:
            resolve_pretrained(self.pretrained, f"{self.registry_name} policy")

    @abstractmethod
    def config_class(self) -> type:
        """The lerobot ``PreTrainedConfig`` subclass; importing it registers the policy type."""

    @abstractmethod
    def backbone_fields(self, sensor_image_keys: list[str]) -> dict[str, Any]:
        """Config fields of this backbone: from the pretrained checkpoint, the tiny spec or the defaults."""

    def make_config(
        self,
        input_features: dict[str, Any],
        output_features: dict[str, Any],
        sensor_image_keys: list[str],
        pipeline: dict[str, Any],
        device: str,
    ):
        """The lerobot ``PreTrainedConfig`` subclass instance for this backbone (``preflight()`` first)."""
        config_class = self.config_class()  # registers the policy type before a checkpoint's config loads
        fields = self.backbone_fields(list(sensor_image_keys))
        if self.tiny is not None and not self.pretrained:
            fields.update(self.tiny_policy)
        fields.update(self.policy_overrides)
        if "n_action_steps" in fields and fields["n_action_steps"] is None:
            # the tiny schedule's null: run each chunk whole, however long the run's chunks are
            fields["n_action_steps"] = fields["chunk_size"]
        for name in self.tuple_fields:
            if name in fields:
                fields[name] = tuple(fields[name])
        return config_class(
            input_features=input_features,
            output_features=output_features,
            sensor_image_keys=list(sensor_image_keys),
            omnivla_pipeline=pipeline,
            device=device,
            pretrained_path=self.pretrained,
            push_to_hub=False,
            **fields,
        )

    @abstractmethod
    def policy_class(self) -> type:
        """The lerobot ``PreTrainedPolicy`` subclass."""

    @abstractmethod
    def make_processors(self, config, dataset_stats: dict[str, dict[str, torch.Tensor]] | None):
        """lerobot (preprocessor, postprocessor) pipelines for ``config``."""

    def add_adapters(self, policy) -> None:
        """LoRA adapters on ``lora_parts`` when ``backbone.lora.r > 0`` (after any weights are loaded); the
        policy keeps the scaling so that export merges them (``omnivla.backbones.lora.merged_state_dict``).
        """
        if not self.lora.enabled:
            return
        layers = add_adapters(policy, self.lora, self.lora_parts)
        policy.lora_scaling = self.lora.scaling
        log.info(
            "LoRA r=%d alpha=%g on %d layers of %s",
            self.lora.r,
            self.lora.alpha,
            len(layers),
            self.lora_parts,
        )

    def build_policy(self, config):
        """A fresh policy, or pretrained weights when the config names them."""
        cls = self.policy_class()
        if config.pretrained_path:
            return cls.from_pretrained(str(config.pretrained_path), config=config, strict=self.strict_load)
        return cls(config)

"""What every backbone plugin provides, and the pieces SmolVLA and Pi0 share.

A backbone plugin turns (input features, output features, sensor image keys, dataset stats) into a lerobot
``PreTrainedPolicy`` plus its pre/post-processors. Sensor images get their own projector, a copy of the RGB
projector; RGB cameras keep the original one.
"""

from __future__ import annotations

import copy
import logging
import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import torch
from torch import nn

log = logging.getLogger(__name__)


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

    Projectors the checkpoint did contain (an OmniVLA checkpoint) keep their trained weights.
    """
    copied = []
    for name, proj in projectors.items():
        if any(k.startswith(f"{prefix}{name}.") for k in missing_keys):
            proj.load_state_dict(rgb_projector.state_dict())
            copied.append(name)
    return copied


def parameter_report(policy: nn.Module) -> dict[str, int]:
    total = sum(p.numel() for p in policy.parameters())
    trainable = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    return {"params_total": total, "params_trainable": trainable}


class BackbonePlugin(ABC):
    """Builds a lerobot policy for OmniVLA. Subclasses register with ``@BACKBONES.register(name)``."""

    registry_name: str
    #: lerobot policy type (config.json "type") of the policies this plugin builds
    policy_type: str
    pretrained: str | None = None

    def preflight(self) -> None:
        """Fail within seconds, with instructions, when pretrained weights cannot be reached."""
        if self.pretrained:
            resolve_pretrained(self.pretrained, f"{self.registry_name} policy")

    @abstractmethod
    def make_config(
        self,
        input_features: dict[str, Any],
        output_features: dict[str, Any],
        sensor_image_keys: list[str],
        pipeline: dict[str, Any],
        device: str,
    ):
        """The lerobot ``PreTrainedConfig`` subclass instance for this backbone."""

    @abstractmethod
    def policy_class(self) -> type:
        """The lerobot ``PreTrainedPolicy`` subclass."""

    @abstractmethod
    def make_processors(self, config, dataset_stats: dict[str, dict[str, torch.Tensor]] | None):
        """lerobot (preprocessor, postprocessor) pipelines for ``config``."""

    def build_policy(self, config):
        """A fresh policy, or pretrained weights when the config names them."""
        cls = self.policy_class()
        if config.pretrained_path:
            return cls.from_pretrained(str(config.pretrained_path), config=config)
        return cls(config)


def ensure_dir(path: str | Path) -> Path:
    p = Path(path).expanduser()
    p.mkdir(parents=True, exist_ok=True)
    return p

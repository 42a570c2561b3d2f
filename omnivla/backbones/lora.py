"""LoRA (peft) on the language model and the action expert: low-rank adapters train there instead of the
weights, everything else trains as configured (sensor projectors, action and state projections, a tiny
encoder); the exported policy folder has the adapters merged into the weights, so it loads without peft.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import torch
from torch import nn

ADAPTER = "default"
LORA_MARK = ".lora_"
_A, _B, _BASE = f".lora_A.{ADAPTER}.weight", f".lora_B.{ADAPTER}.weight", ".base_layer."


@dataclass(frozen=True)
class LoraSettings:
    """``backbone.lora``; ``r: 0`` is off."""

    r: int = 0
    alpha: float = 16.0
    dropout: float = 0.0
    #: linear layers (by name) that get adapters inside the adapted parts
    target_modules: Sequence[str] = field(default=("q_proj", "k_proj", "v_proj", "o_proj"))

    @classmethod
    def from_config(cls, lora_cfg: Mapping | None) -> LoraSettings:
        values = dict(lora_cfg or {})
        unknown = sorted(set(values) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"backbone.lora: unknown key(s) {unknown}; keys: {', '.join(cls.__dataclass_fields__)}"
            )
        settings = cls(**values)
        if settings.r < 0 or (settings.r and not settings.target_modules):
            raise ValueError(f"backbone.lora: r must be >= 0 with target_modules set, got {values}")
        return settings

    @property
    def enabled(self) -> bool:
        return self.r > 0

    @property
    def scaling(self) -> float:
        return self.alpha / self.r


def add_adapters(policy: nn.Module, settings: LoraSettings, parts: Sequence[str]) -> list[str]:
    """Adapters on ``settings.target_modules`` inside the modules whose names contain one of ``parts``; those
    parts' own weights freeze, every other parameter keeps its ``requires_grad``. Returns the adapted
    layers' names."""
    try:
        from peft import LoraConfig, inject_adapter_in_model
    except ImportError as exc:
        raise ImportError('backbone.lora.r > 0 needs peft: pip install -e ".[lora]"') from exc
    inside = "|".join(re.escape(p) for p in parts)
    layers = "|".join(re.escape(t) for t in settings.target_modules)
    pattern = rf".*({inside}).*\.({layers})"
    targets = [n for n, m in policy.named_modules() if isinstance(m, nn.Linear) and re.fullmatch(pattern, n)]
    if not targets:
        raise ValueError(
            f"backbone.lora: no linear layer named {list(settings.target_modules)} in {list(parts)}"
        )
    trainable = {n: p.requires_grad for n, p in policy.named_parameters()}
    config = LoraConfig(
        r=settings.r, lora_alpha=settings.alpha, lora_dropout=settings.dropout, target_modules=pattern
    )
    inject_adapter_in_model(config, policy, adapter_name=ADAPTER)
    for name, param in policy.named_parameters():
        if LORA_MARK in name:
            param.requires_grad = True
        elif any(p in name for p in parts):  # an adapted part: its weights stay as loaded
            param.requires_grad = False
        else:  # peft freezes the whole model: the rest trains as it did
            param.requires_grad = trainable.get(name, trainable.get(name.replace(_BASE, "."), False))
    return targets


def merged_state_dict(state: Mapping[str, torch.Tensor], scaling: float) -> dict[str, torch.Tensor]:
    """A state dict with adapters -> the plain model's: each adapted weight W + (B @ A) * scaling under its
    original name, the adapters dropped."""
    merged = {}
    for key, value in state.items():
        if LORA_MARK in key:
            continue
        merged[key.replace(_BASE, ".")] = value
    for key in (k for k in state if k.endswith(_A)):
        layer = key[: -len(_A)]
        base = state[f"{layer}{_BASE}weight"]
        delta = state[f"{layer}{_B}"].float() @ state[key].float() * scaling
        merged[f"{layer}.weight"] = (base.float() + delta).to(base.dtype)
    return merged

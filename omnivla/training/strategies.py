"""Distributed strategies tuned for VLA backbones (Pi0 is ~3.3B parameters)."""

from __future__ import annotations

import functools

from torch import nn


def is_transformer_block(module: nn.Module) -> bool:
    """Gemma/Llama decoder layers and SigLIP encoder layers, whatever module defines them.

    lerobot's PiGemma creates its decoder-layer class at import time, so blocks are matched by class name.
    """
    return type(module).__name__.endswith(("DecoderLayer", "EncoderLayer"))


def vla_fsdp(
    sharding_strategy: str = "FULL_SHARD",
    activation_checkpointing: bool = True,
    cpu_offload: bool = False,
    state_dict_type: str = "full",
):
    """FSDP sharding each transformer block; ``use_orig_params`` because the frozen vision encoder and the
    trainable rest may share a wrapped unit."""
    from lightning.pytorch.strategies import FSDPStrategy
    from torch.distributed.fsdp.wrap import lambda_auto_wrap_policy

    policy = functools.partial(lambda_auto_wrap_policy, lambda_fn=is_transformer_block)
    return FSDPStrategy(
        auto_wrap_policy=policy,
        activation_checkpointing_policy=policy if activation_checkpointing else None,
        sharding_strategy=sharding_strategy,
        cpu_offload=cpu_offload,
        state_dict_type=state_dict_type,
        use_orig_params=True,
    )

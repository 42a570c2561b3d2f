"""Load an exported OmniVLA policy folder (lerobot format) without knowing which backbone made it."""

from __future__ import annotations

import json
from pathlib import Path

from omnivla.registry import BACKBONES


def load_policy(folder: str | Path, device: str | None = None):
    """(policy, preprocessor, postprocessor) from a folder written by training (``<run>/policy``)."""
    from lerobot.policies.factory import make_pre_post_processors

    folder = Path(folder).expanduser()
    config_file = folder / "config.json"
    if not config_file.exists():
        raise FileNotFoundError(f"{config_file} not found: not a lerobot policy folder")
    policy_type = json.loads(config_file.read_text()).get("type")
    plugins = {BACKBONES.get(name).policy_type: BACKBONES.get(name) for name in BACKBONES.names()}
    if policy_type not in plugins:
        raise ValueError(
            f"{config_file} has policy type '{policy_type}'; "
            f"OmniVLA backbones load: {', '.join(sorted(plugins))}"
        )
    policy_cls = plugins[policy_type]().policy_class()
    overrides = {"device": device} if device else {}
    policy = policy_cls.from_pretrained(str(folder), **overrides)
    # lerobot's own loader: the right batch/action converters, relative/absolute action steps reconnected
    # the processors' device step follows the policy (a CPU-trained checkpoint evaluated on GPU, or back)
    device_override = {"device_processor": {"device": str(policy.config.device)}}
    pre, post = make_pre_post_processors(
        policy.config, pretrained_path=str(folder), preprocessor_overrides=device_override
    )
    return policy, pre, post

"""The backbone plugins follow lerobot's per-policy layout, so lerobot's own factory finds their policy class
and processors by its naming convention, and their constructors do what lerobot's parent constructors do."""

from __future__ import annotations

import ast
import inspect
import textwrap

import pytest
import torch
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.policies.pi0.modeling_pi0 import PI0Policy
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy

from omnivla.backbones.testing import ACTION_DIM, STATE_DIM, batch, make_tiny, stats

THERMAL = "observation.images.thermal"
CAMERA = "observation.images.top"


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    return tmp_path_factory.mktemp("assets")


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_lerobots_factory_finds_the_policy_and_its_processors_by_convention(backbone, assets):
    plugin, policy, pre, _ = make_tiny(backbone, [THERMAL], assets)
    config = policy.config
    assert type(config).__module__.endswith(f"configuration_omnivla_{backbone}")
    assert get_policy_class(config.type) is type(policy)
    dataset_stats = stats({"observation.state": STATE_DIM, "action": ACTION_DIM})
    lerobot_pre, lerobot_post = make_pre_post_processors(config, dataset_stats=dataset_stats)
    ours = pre(batch([THERMAL, CAMERA]))
    theirs = lerobot_pre(batch([THERMAL, CAMERA]))
    assert sorted(ours) == sorted(theirs)
    for key, value in ours.items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, theirs[key]), key
    action = torch.randn(2, ACTION_DIM)
    assert torch.equal(lerobot_post(action), plugin.make_processors(config, dataset_stats)[1](action))


def _constructor_steps(cls: type) -> set[str]:
    """What a constructor does to ``self`` and ``config``: attributes it sets and methods it calls."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls.__init__)))
    steps = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Attribute) and getattr(target.value, "id", None) == "self":
                    steps.add(f"self.{target.attr} =")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            owner = getattr(node.func.value, "id", None)
            if owner in ("self", "config"):
                steps.add(f"{owner}.{node.func.attr}()")
            if isinstance(node.func.value, ast.Attribute) and node.func.value.attr == "model":
                steps.add(f"self.model.{node.func.attr}()")
    return steps


@pytest.mark.parametrize(
    ("ours", "parent"),
    [
        ("omnivla_plugins.backbones.smolvla.modeling_omnivla_smolvla:OmniVLASmolVLAPolicy", SmolVLAPolicy),
        ("omnivla_plugins.backbones.pi0.modeling_omnivla_pi0:OmniVLAPi0Policy", PI0Policy),
    ],
)
def test_constructor_does_every_step_of_lerobots_parent_constructor(ours, parent):
    """The parent constructor builds lerobot's own core model (Pi0's at full PaliGemma size), so ours builds
    the OmniVLA model instead and repeats the parent's other steps; a step lerobot adds fails here."""
    import importlib

    module, name = ours.split(":")
    cls = getattr(importlib.import_module(module), name)
    missing = _constructor_steps(parent) - _constructor_steps(cls)
    assert missing == set(), f"{name}.__init__ lacks {sorted(missing)} of {parent.__name__}.__init__"

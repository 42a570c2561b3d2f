"""backbone.lora: adapters on the language model and the action expert train, those parts' weights do not;
the export merges the adapters (as peft's own merge does), so the folder loads without them."""

from __future__ import annotations

import pytest
import torch
from safetensors.torch import load_file

from omnivla.backbones.base import ADAPTERS, parameter_report
from omnivla.backbones.loading import load_policy
from omnivla.backbones.lora import LoraSettings, add_adapters, merged_state_dict
from omnivla.backbones.testing import batch, make_tiny
from omnivla.training.callbacks import export_policy
from omnivla.training.train import build
from tests.conftest import TINY_DATA, compose_config

THERMAL = "observation.images.thermal"
CAMERA = "observation.images.top"
BASE = ".base_layer."


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    return tmp_path_factory.mktemp("assets")


def _adapted(backbone, assets, r=4):
    plugin, policy, pre, _ = make_tiny(backbone, [THERMAL], assets)
    before = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    layers = add_adapters(policy, LoraSettings(r=r, alpha=8), plugin.lora_parts)
    return plugin, policy, pre, before, layers


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_only_adapters_change_in_the_adapted_parts(backbone, assets):
    plugin, policy, pre, before, layers = _adapted(backbone, assets)
    assert layers and all(any(p in n for p in plugin.lora_parts) for n in layers)
    policy.train()
    optimiser = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=1e-2)
    for step in range(2):
        loss, _ = policy.forward(pre(batch([THERMAL, CAMERA], seed=step)))
        loss.backward()
        optimiser.step()
        optimiser.zero_grad()
    after = policy.state_dict()
    adapters = [k for k in after if ".lora_" in k]
    assert adapters and any(
        not torch.equal(after[k], torch.zeros_like(after[k])) for k in adapters if "lora_B" in k
    )
    for key, value in after.items():
        if ".lora_" in key:
            continue
        original = key.replace(BASE, ".")
        if any(p in key for p in plugin.lora_parts):
            assert torch.equal(value, before[original]), f"{key} changed"
    projector = next(k for k in after if "sensor_projectors" in k and k.endswith("weight"))
    assert not torch.equal(after[projector], before[projector])  # the rest trains as configured


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_merge_is_pefts_own_and_the_plain_model_acts_the_same(backbone, assets):
    from peft.tuners.lora import LoraLayer

    _, policy, pre, _, _ = _adapted(backbone, assets)
    with torch.no_grad():  # adapters that do something (lora_B starts at zero)
        for name, param in policy.named_parameters():
            if "lora_B" in name:
                param.normal_(0, 0.05)
    merged = merged_state_dict(policy.state_dict(), scaling=8 / 4)
    assert not any(".lora_" in k or BASE in k for k in merged)
    _, plain, _, _ = make_tiny(backbone, [THERMAL], assets)
    plain.load_state_dict(merged, strict=True)
    policy.eval()
    plain.eval()
    b = pre(batch([THERMAL, CAMERA], seed=7))
    torch.manual_seed(0)
    adapted_loss, _ = policy.forward(b)
    torch.manual_seed(0)
    plain_loss, _ = plain.forward(b)
    torch.testing.assert_close(plain_loss, adapted_loss, rtol=1e-4, atol=1e-5)
    for name, module in policy.named_modules():  # peft's merge, an independent computation
        if isinstance(module, LoraLayer):
            module.merge()
            torch.testing.assert_close(
                merged[f"{name}.weight"], module.base_layer.weight, rtol=1e-5, atol=1e-6
            )


def test_a_lora_run_reports_what_trains_and_exports_a_plain_folder(data_dir, tmp_path):
    overrides = [f"data.dir={data_dir}", *TINY_DATA, "train.batch_size=2", "logger=csv", "backbone.lora.r=4"]
    module, datamodule = build(compose_config(overrides, tmp_path))
    report = parameter_report(module.policy)
    assert report[ADAPTERS]["trainable"] == report[ADAPTERS]["total"] > 0
    assert report["language model"]["trainable"] == 0
    assert report["action expert"]["trainable"] < report["action expert"]["total"]  # projections train
    folder = export_policy(module, tmp_path / "policy")
    keys = load_file(folder / "model.safetensors").keys()
    assert not any(".lora_" in k or BASE in k for k in keys)
    policy, _, _ = load_policy(folder)
    assert not any(".lora_" in n for n, _ in policy.named_parameters())


def test_bad_lora_settings_are_named():
    with pytest.raises(ValueError, match="unknown key"):
        LoraSettings.from_config({"rank": 4})
    with pytest.raises(ValueError, match="r must be >= 0"):
        LoraSettings.from_config({"r": -1})

"""Backbones at full fidelity: vanilla lerobot with rgb, the paper's freezing, pretrained initialisation."""

from __future__ import annotations

import re

import pytest
import torch
from lerobot.policies.pi0.modeling_pi0 import PI0Pytorch
from lerobot.policies.smolvla.modeling_smolvla import VLAFlowMatching

from omnivla.backbones.base import SensorMismatchError, parameter_report
from omnivla.backbones.testing import CHUNK, batch, features, make_tiny, vanilla_smolvla
from omnivla.perception.pipeline import build_plugin
from omnivla.registry import BACKBONES

CAMERA = "observation.images.top"
THERMAL = "observation.images.thermal"


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    return tmp_path_factory.mktemp("models")


def prefix_inputs(policy, backbone, b):
    prepare = policy.prepare_images if backbone == "smolvla" else policy._preprocess_images
    images, masks = prepare(b)
    lang = (b["observation.language.tokens"], b["observation.language.attention_mask"])
    extra = {"state": policy.prepare_state(b)} if backbone == "smolvla" else {}
    return (images, masks, *lang), extra


@pytest.mark.parametrize(("backbone", "vanilla"), [("smolvla", VLAFlowMatching), ("pi0", PI0Pytorch)])
def test_rgb_prefix_is_lerobots_own(backbone, vanilla, assets):
    """With no sensor images, the prefix equals lerobot's embed_prefix exactly (the only overridden step)."""
    _, policy, pre, _ = make_tiny(backbone, [], assets)
    b = pre(batch([CAMERA]))
    args, extra = prefix_inputs(policy, backbone, b)
    with torch.no_grad():
        ours = policy.model.embed_prefix(*args, **extra)
        theirs = vanilla.embed_prefix(policy.model, *args, **extra)
    for a, t in zip(ours, theirs, strict=True):
        torch.testing.assert_close(a, t, rtol=0, atol=0)


def test_rgb_policy_equals_vanilla_lerobot_smolvla(assets):
    _, ours, pre, _ = make_tiny("smolvla", [], assets)
    cfg = ours.config
    vanilla = vanilla_smolvla(ours)
    missing, unexpected = vanilla.load_state_dict(ours.state_dict(), strict=True)
    assert not missing and not unexpected
    b = pre(batch([CAMERA]))
    noise = torch.randn(2, CHUNK, cfg.max_action_dim, generator=torch.Generator().manual_seed(1))
    time = torch.tensor([0.3, 0.8])
    loss_ours, _ = ours.forward(dict(b), noise=noise, time=time)
    loss_vanilla, _ = vanilla.forward(dict(b), noise=noise, time=time)
    torch.testing.assert_close(loss_ours, loss_vanilla, rtol=0, atol=0)
    ours.eval(), vanilla.eval()
    b.pop("action")
    torch.testing.assert_close(
        ours.predict_action_chunk(dict(b), noise=noise), vanilla.predict_action_chunk(dict(b), noise=noise)
    )


def test_flow_matching_times_are_lerobots_unless_the_config_sets_the_beta(assets):
    _, ours, _, _ = make_tiny("smolvla", [], assets)
    torch.manual_seed(0)
    default = ours.model.sample_time(4096, "cpu")
    torch.manual_seed(0)
    torch.testing.assert_close(default, VLAFlowMatching.sample_time(ours.model, 4096, "cpu"), rtol=0, atol=0)
    _, shifted, _, _ = make_tiny(
        "smolvla", [], assets, time_sampling_beta_alpha=1.0, time_sampling_beta_beta=3.0
    )
    t = (shifted.model.sample_time(40_000, "cpu") - 0.001) / 0.999  # back to the Beta's own [0, 1]
    # Beta(1, 3): mean 1 / (1 + 3); P(t < 1/2) = 1 - (1 - 1/2)^3
    assert abs(t.mean().item() - 0.25) < 0.005
    assert abs((t < 0.5).float().mean().item() - 0.875) < 0.005


def test_noise_copies_share_one_prefix_and_average_lerobots_loss_over_the_repeated_batch(assets):
    """k noisy copies per sample, read from one prefix cache, give exactly lerobot's joint forward on the
    batch repeated k times (sample by sample, copies contiguous), and the same gradients to the encoder."""
    copies, bsize = 3, 2
    _, policy, pre, _ = make_tiny("smolvla", [THERMAL], assets, noise_samples_per_observation=copies)
    b = pre(batch([THERMAL, CAMERA], batch_size=bsize))
    (images, masks, tokens, token_masks), extra = prefix_inputs(policy, "smolvla", b)
    state, actions = extra["state"], policy.prepare_action(b)
    g = torch.Generator().manual_seed(1)
    noise = torch.randn(bsize * copies, *actions.shape[1:], generator=g)
    time = torch.rand(bsize * copies, generator=g)
    ours = policy.model.forward(images, masks, tokens, token_masks, state, actions, noise, time)
    assert ours.shape == actions.shape  # one loss per sample: lerobot's padding masks apply unchanged

    def repeat(x):
        return x.repeat_interleave(copies, dim=0)

    reference = VLAFlowMatching.forward(
        policy.model,
        [repeat(i) for i in images],
        [repeat(m) for m in masks],
        repeat(tokens),
        repeat(token_masks),
        repeat(state),
        repeat(actions),
        noise,
        time,
    )
    expected = reference.view(bsize, copies, *reference.shape[1:]).mean(dim=1)
    torch.testing.assert_close(ours, expected, rtol=1e-5, atol=1e-6)

    encoder = policy.model.vlm_with_expert.get_vlm_model().vision_model.embeddings.patch_embedding.weight
    projector = next(policy.model.projector_for(THERMAL).parameters())
    grads = []
    for loss in (ours, expected):
        policy.zero_grad(set_to_none=True)
        loss.mean().backward(retain_graph=True)
        grads.append([encoder.grad, projector.grad])
    for got, want in zip(*grads, strict=True):
        assert got is not None and want.abs().sum() > 0, "the images get no gradient through the cache"
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-7)

    b["action_is_pad"] = torch.zeros(bsize, CHUNK, dtype=torch.bool)  # the policy's loss reads its masks
    b["action_is_pad"][:, 3:] = True
    loss, _ = policy.forward(dict(b))
    assert torch.isfinite(loss)


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"noise_samples_per_observation": 0}, "noise_samples_per_observation"),
        ({"noise_samples_per_observation": 2, "use_cache": False}, "use_cache"),
    ],
)
def test_noise_copies_refuse_a_setting_they_cannot_run(fields, named, assets):
    with pytest.raises(ValueError, match=named):
        make_tiny("smolvla", [], assets, **fields)


def _pi0_loss(policy, b):
    torch.manual_seed(0)
    return policy.forward(dict(b))[0].item()


def test_pi0_padded_steps_no_longer_count_in_the_loss(assets):
    _, policy, pre, _ = make_tiny("pi0", [THERMAL], assets)
    policy.train()
    b = pre(batch([THERMAL, CAMERA]))
    pad = torch.zeros(2, CHUNK, dtype=torch.bool)
    pad[:, 3:] = True  # the episode ended after 3 steps
    b["action_is_pad"] = pad
    changed = dict(b)
    changed["action"] = b["action"].clone()
    changed["action"][:, 3:] += 5.0  # what lerobot repeats past the end must not matter
    assert _pi0_loss(policy, b) == pytest.approx(_pi0_loss(policy, changed), abs=1e-6)

    policy.config.mask_padded_actions = False  # lerobot 0.6.1's behaviour: padded steps change the loss
    assert _pi0_loss(policy, b) != pytest.approx(_pi0_loss(policy, changed), abs=1e-3)

    no_pad = dict(b, action_is_pad=torch.zeros(2, CHUNK, dtype=torch.bool))
    lerobot_loss = _pi0_loss(policy, no_pad)
    policy.config.mask_padded_actions = True
    assert _pi0_loss(policy, no_pad) == pytest.approx(lerobot_loss, abs=1e-6)


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_freezing_follows_the_paper_and_is_configurable(backbone, assets):
    _, random_encoder, _, _ = make_tiny(
        backbone, [THERMAL], assets
    )  # tiny random weights: the encoder trains
    report = parameter_report(random_encoder)
    assert report["vision encoder"]["trainable"] > 0  # all of it but, for Pi0, the unused pooling head

    _, policy, _, _ = make_tiny(
        backbone, [THERMAL], assets, freeze_vision_encoder=True
    )  # the paper's freezing
    report = parameter_report(policy)
    assert report["vision encoder"]["trainable"] == 0 < report["vision encoder"]["total"]
    assert report["sensor projectors"]["trainable"] == report["sensor projectors"]["total"] > 0
    assert report["language model"]["trainable"] > 0
    assert report["action expert"]["trainable"] > 0
    assert report["all"]["total"] == sum(p.numel() for p in policy.parameters())

    _, expert_only, _, _ = make_tiny(backbone, [THERMAL], assets, train_expert_only=True)
    report = parameter_report(expert_only)
    assert report["language model"]["trainable"] == 0 and report["vision encoder"]["trainable"] == 0
    assert report["action expert"]["trainable"] > 0
    assert report["sensor projectors"]["trainable"] == report["sensor projectors"]["total"]


def _save_rgb_checkpoint(backbone, assets, folder, chunk=7):
    """A stand-in for smolvla_base / pi0_base: an RGB-only checkpoint with its own weights and chunk size."""
    if backbone == "smolvla":
        _, ours, _, _ = make_tiny("smolvla", [], assets)
        policy = vanilla_smolvla(ours, chunk_size=chunk, n_action_steps=chunk, train_expert_only=True)
    else:
        _, policy, _, _ = make_tiny("pi0", [], assets, chunk_size=chunk, n_action_steps=chunk)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(torch.randn_like(p) * 0.01)  # weights no fresh init would give
    policy.save_pretrained(folder)
    return policy


def _from_pretrained(backbone, folder, sensor_keys, assets, extra=None):
    params = {"plugin": backbone, "pretrained": str(folder), "assets_dir": str(assets), **(extra or {})}
    plugin = build_plugin(BACKBONES, params, "backbone")
    plugin.preflight()  # as train.build does before make_config
    inputs, outputs = features(sensor_keys)
    config = plugin.make_config(inputs, outputs, sensor_keys, {}, "cpu")
    return config, plugin.build_policy(config)


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_pretrained_rgb_checkpoint_seeds_the_sensor_projector_from_its_rgb_projector(
    backbone, assets, tmp_path
):
    source = _save_rgb_checkpoint(backbone, assets, tmp_path / "base")
    config, policy = _from_pretrained(backbone, tmp_path / "base", [THERMAL], assets)
    assert config.chunk_size == 7  # architecture and chunking come from the checkpoint
    assert config.freeze_vision_encoder and not config.train_expert_only  # the paper's freezing
    loaded = dict(policy.state_dict())
    for key, value in source.state_dict().items():
        torch.testing.assert_close(loaded[key], value, rtol=0, atol=0, msg=key)  # nothing left random
    rgb = policy.model.rgb_projector.state_dict()
    for key, value in policy.model.sensor_projectors["thermal"].state_dict().items():
        torch.testing.assert_close(value, rgb[key], rtol=0, atol=0)
    assert policy.projectors_copied_from_rgb == ["thermal"]


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_omnivla_checkpoint_restores_its_trained_projectors(backbone, assets, tmp_path):
    _, trained, _, _ = make_tiny(backbone, [THERMAL], assets)
    with torch.no_grad():
        for p in trained.model.sensor_projectors.parameters():
            p.mul_(-2.0)  # trained away from the RGB projector
    trained.save_pretrained(tmp_path / "omni")
    _, policy = _from_pretrained(backbone, tmp_path / "omni", [THERMAL], assets)
    assert policy.projectors_copied_from_rgb == []
    want = trained.model.sensor_projectors.state_dict()
    for key, value in policy.model.sensor_projectors.state_dict().items():
        torch.testing.assert_close(value, want[key], rtol=0, atol=0)


def _edit_weights(folder, edit):
    from safetensors.torch import load_file, save_file

    file = folder / "model.safetensors"
    state = load_file(file)
    edit(state)
    save_file(state, file, metadata={"format": "pt"})


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_checkpoint_that_does_not_fit_is_refused_naming_the_keys(backbone, assets, tmp_path):
    """Both backbones load strictly: no tensor left random, no checkpoint tensor dropped without a word."""
    _, trained, _, _ = make_tiny(backbone, [THERMAL], assets)
    trained.save_pretrained(tmp_path / "omni")

    def drop_and_rename(state):
        del state["model.action_out_proj.bias"]
        state["model.state_projection.weight"] = state.pop("model.state_proj.weight")

    _edit_weights(tmp_path / "omni", drop_and_rename)
    names = r"missing keys .*model\.action_out_proj\.bias.*unexpected keys .*model\.state_projection\.weight"
    with pytest.raises(RuntimeError, match=names):
        _from_pretrained(backbone, tmp_path / "omni", [THERMAL], assets)  # the training path
    policy_cls = BACKBONES.get(backbone)().policy_class()
    with pytest.raises(RuntimeError, match=names):
        policy_cls.from_pretrained(tmp_path / "omni")  # load_policy's path, lerobot's factory's
    relaxed = policy_cls.from_pretrained(tmp_path / "omni", strict=False)  # asked for: loads, logs the keys
    torch.testing.assert_close(
        relaxed.model.action_in_proj.weight, trained.model.action_in_proj.weight, rtol=0, atol=0
    )
    _, configured = _from_pretrained(backbone, tmp_path / "omni", [THERMAL], assets, {"strict_load": False})
    torch.testing.assert_close(  # backbone.strict_load=false: the training path loads it too
        configured.model.action_in_proj.weight, trained.model.action_in_proj.weight, rtol=0, atol=0
    )


@pytest.mark.parametrize("backbone", ["pi0"])  # SmolVLA's connector is one tensor: never partly present
def test_partly_present_sensor_projector_is_refused_not_recopied(backbone, assets, tmp_path):
    _, trained, _, _ = make_tiny(backbone, [THERMAL], assets)
    trained.save_pretrained(tmp_path / "omni")
    removed = []

    def drop_one_projector_tensor(state):
        removed.append(next(k for k in sorted(state) if k.startswith("model.sensor_projectors.thermal.")))
        del state[removed[0]]

    _edit_weights(tmp_path / "omni", drop_one_projector_tensor)
    with pytest.raises(RuntimeError, match=re.escape(removed[0])):
        _from_pretrained(backbone, tmp_path / "omni", [THERMAL], assets)


def test_checkpoint_with_other_sensors_is_refused_naming_both(assets, tmp_path):
    _, trained, _, _ = make_tiny("smolvla", [THERMAL], assets)
    trained.save_pretrained(tmp_path / "omni")
    with pytest.raises(SensorMismatchError, match=r"thermal.*observation\.images\.mmwave"):
        _from_pretrained("smolvla", tmp_path / "omni", ["observation.images.mmwave"], assets)


def test_lerobots_own_factory_loads_an_omnivla_checkpoint(assets, tmp_path):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class

    from omnivla_plugins.backbones.smolvla.modeling_omnivla_smolvla import OmniVLASmolVLAPolicy

    _, trained, _, _ = make_tiny("smolvla", [THERMAL], assets)
    trained.save_pretrained(tmp_path / "omni")
    config = PreTrainedConfig.from_pretrained(tmp_path / "omni")
    assert config.type == "omnivla_smolvla"
    assert list(config.image_features) == [THERMAL, CAMERA]  # token order is recorded
    policy_cls = get_policy_class(config.type)
    assert policy_cls is OmniVLASmolVLAPolicy
    policy = policy_cls.from_pretrained(tmp_path / "omni")
    assert policy.config.sensor_image_keys == [THERMAL]


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_every_trainable_parameter_gets_a_gradient(backbone, assets):
    """DDP without find_unused_parameters needs it; frozen parts must get none."""
    _, policy, pre, _ = make_tiny(backbone, [THERMAL], assets)
    policy.train()
    loss, _ = policy.forward(pre(batch([THERMAL, CAMERA])))
    loss.backward()
    no_grad = [n for n, p in policy.named_parameters() if p.requires_grad and p.grad is None]
    assert no_grad == []
    assert all(p.grad is None for p in policy.parameters() if not p.requires_grad)


@pytest.mark.parametrize("spelling", ["~/w/base", "$WEIGHTS/base", "${WEIGHTS}/base"])
def test_pretrained_folder_given_with_home_or_an_environment_variable_loads(
    spelling, assets, tmp_path, monkeypatch
):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("WEIGHTS", str(tmp_path / "w"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    _save_rgb_checkpoint("smolvla", assets, tmp_path / "w" / "base")
    config, _ = _from_pretrained("smolvla", spelling, [THERMAL], assets)
    assert config.chunk_size == 7  # read from the folder, not a hub lookup of the literal string


def test_pi0_checkpoint_whose_tokenizer_is_missing_fails_in_preflight(assets, tmp_path, monkeypatch):
    """The tokenizer loads only after the (3B) model is built: preflight must find a missing one first."""
    import json

    from omnivla.backbones.base import PretrainedUnavailableError

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    _save_rgb_checkpoint("pi0", assets, tmp_path / "base")
    config_file = tmp_path / "base" / "config.json"
    config = json.loads(config_file.read_text())
    config["tokenizer_name"] = str(tmp_path / "no_tokenizer_here")
    config_file.write_text(json.dumps(config))
    params = {"plugin": "pi0", "pretrained": str(tmp_path / "base"), "assets_dir": str(assets)}
    plugin = build_plugin(BACKBONES, params, "backbone")
    with pytest.raises(PretrainedUnavailableError, match="tokenizer.*no_tokenizer_here"):
        plugin.preflight()
    plugin = build_plugin(BACKBONES, params | {"tokenizer": config["tokenizer_name"]}, "backbone")
    with pytest.raises(PretrainedUnavailableError, match="backbone.tokenizer"):
        plugin.preflight()


def test_masked_flow_loss_ignores_padded_steps_and_counts_real_ones():
    """The loss mask itself, on per-step losses (no replacement of padded targets in between)."""
    from omnivla_plugins.backbones.pi0.modeling_omnivla_pi0 import masked_flow_loss

    torch.manual_seed(0)
    losses = torch.rand(3, 5, 2)
    pad = torch.tensor([[0, 0, 0, 1, 1], [0, 0, 0, 0, 0], [0, 1, 1, 1, 1]], dtype=torch.bool)
    changed = losses.clone()
    changed[pad] += 100.0  # any value at a padded step
    for reduction in ("mean", "none"):
        torch.testing.assert_close(
            masked_flow_loss(losses, pad, reduction)[0], masked_flow_loss(changed, pad, reduction)[0]
        )
    # by hand: sample means over their own real steps; the batch mean over all real elements
    want_per_sample = torch.stack([losses[0, :3].mean(), losses[1].mean(), losses[2, :1].mean()])
    torch.testing.assert_close(masked_flow_loss(losses, pad, "none")[0], want_per_sample)
    want_mean = (losses[0, :3].sum() + losses[1].sum() + losses[2, :1].sum()) / ((3 + 5 + 1) * 2)
    loss, info = masked_flow_loss(losses, pad)
    torch.testing.assert_close(loss, want_mean)
    assert info["loss"] == pytest.approx(want_mean.item())
    torch.testing.assert_close(masked_flow_loss(changed, torch.zeros_like(pad))[0], changed.mean())
    all_pad = torch.ones(1, 5, dtype=torch.bool)
    assert masked_flow_loss(losses[:1], all_pad, "none")[0].item() == 0.0  # no real step: no NaN


def _last_text_layer(policy):
    return policy.model.vlm_with_expert.get_vlm_model().text_model.layers[-1]


def test_tiny_smolvla_trains_the_key_values_its_expert_reads_a_pretrained_start_keeps_them(assets, tmp_path):
    """lerobot freezes SmolVLA's last VLM layer; its expert still reads the prefix through that layer's
    key/value projections, so a random (tiny) VLM trains those and only those of the layer."""
    _, policy, pre, _ = make_tiny("smolvla", [THERMAL], assets)
    last = _last_text_layer(policy)
    policy.train()
    policy.forward(pre(batch([THERMAL, CAMERA])))[0].backward()
    for name in ("input_layernorm", "self_attn.k_proj", "self_attn.v_proj"):
        weight = last.get_submodule(name).weight
        assert weight.requires_grad and weight.grad is not None and weight.grad.abs().sum() > 0, name
    for name in ("self_attn.q_proj", "self_attn.o_proj", "mlp.down_proj", "post_attention_layernorm"):
        assert not last.get_submodule(name).weight.requires_grad, name  # output unused: lerobot's freezing

    _, kept, _, _ = make_tiny("smolvla", [THERMAL], assets, train_last_vlm_kv=False)
    assert not _last_text_layer(kept).self_attn.k_proj.weight.requires_grad  # lerobot's own freezing

    _save_rgb_checkpoint("smolvla", assets, tmp_path / "base")
    config, pretrained = _from_pretrained("smolvla", tmp_path / "base", [THERMAL], assets)
    assert not config.train_last_vlm_kv
    assert not _last_text_layer(pretrained).self_attn.k_proj.weight.requires_grad
    extra = {"policy": {"train_last_vlm_kv": True}}  # the README's override for pretrained weights
    _, opted_in = _from_pretrained("smolvla", tmp_path / "base", [THERMAL], assets, extra)
    assert _last_text_layer(opted_in).self_attn.k_proj.weight.requires_grad


def test_smolvla_report_says_which_llm_weights_lerobot_keeps_frozen(assets):
    from omnivla.backbones.base import format_parameter_report

    _, policy, _, _ = make_tiny("smolvla", [THERMAL], assets, train_expert_only=False)
    vlm = policy.model.vlm_with_expert.vlm
    frozen = [n for n, p in vlm.named_parameters() if "text_model" in n and not p.requires_grad]
    assert frozen  # lerobot's SmolVLA freezes the last text layer, its norm and lm_head
    text = format_parameter_report(parameter_report(policy), policy.parameter_notes)
    count = sum(p.numel() for n, p in vlm.named_parameters() if n in frozen)
    assert f"note: language model: {count:,} parameters stay frozen" in text
    _, expert_only, _, _ = make_tiny("smolvla", [THERMAL], assets, train_expert_only=True)
    assert expert_only.parameter_notes == []

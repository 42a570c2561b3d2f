import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from omnivla.backbones.base import PretrainedUnavailableError
from omnivla.backbones.testing import batch, make_tiny
from omnivla.perception.pipeline import build_plugin
from omnivla.registry import BACKBONES
from tests.conftest import compose_config

SENSORS = ["observation.images.thermal", "observation.images.mmwave"]
CAMERA = "observation.images.top"


def vision_params(policy, backbone):
    if backbone == "smolvla":
        return policy.model.vlm_with_expert.get_vlm_model().vision_model.parameters()
    return policy.model.paligemma_with_expert.paligemma.model.vision_tower.parameters()


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    return tmp_path_factory.mktemp("models")


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_sensor_projectors_start_as_rgb_projector_and_train_while_vision_is_frozen(backbone, assets):
    _, policy, pre, _ = make_tiny(backbone, SENSORS, assets, freeze_vision_encoder=True)
    rgb_state = policy.model.rgb_projector.state_dict()
    assert set(policy.model.sensor_projectors) == {"thermal", "mmwave"}
    for proj in policy.model.sensor_projectors.values():
        for name, tensor in proj.state_dict().items():
            torch.testing.assert_close(tensor, rgb_state[name], rtol=0, atol=0)
        assert proj is not policy.model.rgb_projector

    policy.train()
    loss, _ = policy.forward(pre(batch([*SENSORS, CAMERA])))
    loss.backward()
    assert all(p.grad is None and not p.requires_grad for p in vision_params(policy, backbone))
    for name, proj in policy.model.sensor_projectors.items():
        grads = [p.grad for p in proj.parameters()]
        assert all(g is not None and g.abs().sum() > 0 for g in grads), name


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_each_sensor_image_goes_through_its_own_projector(backbone, assets):
    """Perturbing the thermal projector changes exactly the thermal image's tokens of the prefix."""
    _, policy, pre, _ = make_tiny(backbone, SENSORS, assets)
    policy.eval()
    b = pre(batch([*SENSORS, CAMERA]))
    prepare = policy.prepare_images if backbone == "smolvla" else policy._preprocess_images
    images, img_masks = prepare(b)
    lang = (b["observation.language.tokens"], b["observation.language.attention_mask"])
    extra = {"state": policy.prepare_state(b)} if backbone == "smolvla" else {}

    def prefix():
        with torch.no_grad():
            return policy.model.embed_prefix(images, img_masks, *lang, **extra)[0]

    n = policy.model.embed_image(images[0], SENSORS[0]).shape[1]  # tokens per image
    before = prefix()
    with torch.no_grad():
        for p in policy.model.sensor_projectors["thermal"].parameters():
            p.add_(0.5)
    after = prefix()
    assert list(policy.model.image_keys) == [*SENSORS, CAMERA]  # token order: sensors, then cameras
    assert not torch.allclose(after[:, :n], before[:, :n])
    torch.testing.assert_close(after[:, n:], before[:, n:], rtol=0, atol=0)


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_the_cpu_scale_tiny_encoders_read_a_64x64_frame_as_16_tokens(backbone, tmp_path):
    """``preset=tiny``'s encoders (docs/RESULTS.md, "How the CPU recipe was found"): SmolVLA's 8-pixel
    patches and 2x pixel shuffle give 8 x 8 / 4 = 16 tokens; Pi0's SigLIP has no shuffle and gets 16 from the
    frame resized to its 32 x 32 resolution (4 x 4 patches of 8 pixels). 64 x 64 through 8-pixel patches
    would be 64 for Pi0."""
    tiny = OmegaConf.to_container(compose_config(["preset=tiny", f"backbone={backbone}"]).backbone.tiny)
    _, policy, pre, _ = make_tiny(backbone, [SENSORS[0]], tmp_path, tiny=tiny)
    policy.eval()
    b = pre(batch([SENSORS[0], CAMERA], size=64))
    prepare = policy.prepare_images if backbone == "smolvla" else policy._preprocess_images
    images, _ = prepare(b)
    with torch.no_grad():
        tokens = [
            policy.model.embed_image(image, key).shape[1]
            for image, key in zip(images, policy.model.image_keys, strict=True)
        ]
    assert tokens == [16, 16]


def test_tiny_pi0_key_value_heads_and_head_width_are_set_in_both_gemmas(tmp_path):
    """Pi0's joint attention concatenates the VLM's and the expert's keys/values, so ``kv_heads`` and
    ``head_dim`` must size both; 8 query heads (lerobot's hard-coded count) read them."""
    _, policy, pre, _ = make_tiny("pi0", [SENSORS[0]], tmp_path, tiny={"kv_heads": 2, "head_dim": 16})
    model = policy.model.paligemma_with_expert
    for gemma in (model.paligemma.model.language_model, model.gemma_expert.model):
        attention = gemma.layers[0].self_attn
        assert attention.k_proj.out_features == attention.v_proj.out_features == 2 * 16
        assert attention.q_proj.out_features == 8 * 16
    policy.train()
    loss, _ = policy.forward(pre(batch([SENSORS[0], CAMERA])))
    loss.backward()
    assert torch.isfinite(loss)
    assert model.gemma_expert.model.layers[0].self_attn.k_proj.weight.grad.abs().sum() > 0


def test_cameras_share_one_vision_pass_with_the_tokens_each_would_get_alone(assets):
    """SmolVLA's cameras go through the vision encoder as one batch; each camera's tokens equal those of
    encoding it alone, through its own projector."""
    _, policy, pre, _ = make_tiny("smolvla", SENSORS, assets)
    policy.eval()
    images, _ = policy.prepare_images(pre(batch([*SENSORS, CAMERA])))
    with torch.no_grad():
        together = policy.model.embed_images(list(images))
        alone = [
            policy.model.embed_image(image, key)
            for image, key in zip(images, policy.model.image_keys, strict=True)
        ]
    assert len(together) == len(images) == 3
    for key, got, want in zip(policy.model.image_keys, together, alone, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6, msg=key)
    assert not torch.allclose(together[0], together[2])  # thermal and the RGB camera differ


ROUND_TRIP = """
import json, sys, torch
sys.path.insert(0, {root!r})
from omnivla.backbones.loading import load_policy
from omnivla.backbones.testing import batch
for folder, cls in {checkpoints!r}:
    policy, pre, post = load_policy(folder)
    assert type(policy).__name__ == cls, type(policy)
    b = batch({keys!r}); b.pop("action")
    torch.manual_seed(123)
    print(json.dumps(post(policy.predict_action_chunk(pre(b))).tolist()))
"""


def test_checkpoint_round_trip_in_a_fresh_process_gives_the_same_actions(assets, tmp_path):
    """Both backbones' checkpoints, loaded in one new interpreter (one start-up of torch and lerobot) that
    never built either model."""
    from tests.conftest import ROOT

    keys = [*SENSORS, CAMERA]
    checkpoints, expected = [], []
    for backbone, cls in [("smolvla", "OmniVLASmolVLAPolicy"), ("pi0", "OmniVLAPi0Policy")]:
        _, policy, pre, post = make_tiny(backbone, SENSORS, assets)
        with torch.no_grad():  # make the sensor projectors differ from the RGB one, as after training
            for p in policy.model.sensor_projectors.parameters():
                p.mul_(1.5)
        folder = tmp_path / backbone
        policy.save_pretrained(folder)
        pre.save_pretrained(folder)
        post.save_pretrained(folder)
        b = batch(keys)
        b.pop("action")
        policy.eval()
        torch.manual_seed(123)
        expected.append(post(policy.predict_action_chunk(pre(b))))
        checkpoints.append((str(folder), cls))

    script = ROUND_TRIP.format(root=str(ROOT), checkpoints=checkpoints, keys=keys)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.strip().splitlines()[-len(checkpoints) :]
    for (folder, _), line, want in zip(checkpoints, lines, expected, strict=True):
        torch.testing.assert_close(torch.tensor(json.loads(line)), want, rtol=1e-5, atol=1e-5, msg=folder)


def test_loading_a_folder_that_is_not_an_omnivla_policy_is_refused(tmp_path):
    from omnivla.backbones.loading import load_policy

    with pytest.raises(FileNotFoundError, match="config.json"):
        load_policy(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"type": "act"}))
    with pytest.raises(ValueError, match="'act'.*omnivla_pi0, omnivla_smolvla"):
        load_policy(tmp_path)


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_missing_image_is_named(backbone, assets):
    _, policy, pre, _ = make_tiny(backbone, SENSORS, assets)
    b = pre(batch([SENSORS[0], CAMERA]))
    with pytest.raises(KeyError, match="observation.images.mmwave"):
        policy.forward(b)


@pytest.mark.parametrize(
    ("backbone", "hub_id"), [("smolvla", "lerobot/smolvla_base"), ("pi0", "lerobot/pi0_base")]
)
def test_unreachable_pretrained_id_fails_fast_with_instructions(backbone, hub_id, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    plugin = build_plugin(BACKBONES, {"plugin": backbone, "pretrained": hub_id}, "backbone")
    start = time.monotonic()
    with pytest.raises(PretrainedUnavailableError) as err:
        plugin.preflight()
    assert time.monotonic() - start < 10
    message = str(err.value)
    assert hub_id in message and "--local-dir" in message and "python train.py" in message


def test_sincos_code_is_unique_smooth_and_linear_in_the_patch_position():
    """The property that lets a read-out generalise to unseen places (MAE's 2-D sin-cos code)."""
    from omnivla.backbones.tiny_init import sincos_2d

    grid, dim = 8, 64
    code = sincos_2d(grid, dim).double()
    rows, cols = torch.meshgrid(torch.arange(grid), torch.arange(grid), indexing="ij")
    place = torch.stack([rows.flatten(), cols.flatten()], 1).double()
    assert torch.cdist(code, code).add(torch.eye(grid * grid) * 1e9).min() > 0.1  # unique per patch
    d_code, d_place = torch.cdist(code, code), torch.cdist(place, place)
    neighbour = d_code[d_place == 1].max()
    assert neighbour < d_code[d_place >= 4].min()  # nearby places have nearby codes
    design = torch.cat([code, torch.ones(grid * grid, 1, dtype=code.dtype)], 1)
    fit = torch.linalg.lstsq(design, place, driver="gelsd").solution
    assert (design @ fit - place).abs().max() < 0.05  # a linear read-out gives (row, column)


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
def test_tiny_encoders_start_from_the_sincos_code_and_a_checkpoint_keeps_its_own(backbone, assets, tmp_path):
    from omnivla.backbones.tiny_init import sincos_2d

    _, policy, _, _ = make_tiny(backbone, SENSORS, assets)
    assert not policy.config.freeze_vision_encoder  # random weights train; a pretrained encoder is frozen
    if backbone == "smolvla":
        embedding = policy.model.vlm_with_expert.get_vlm_model().vision_model.embeddings.position_embedding
    else:
        tower = policy.model.paligemma_with_expert.paligemma.model.vision_tower
        embedding = tower.vision_model.embeddings.position_embedding
    n, dim = embedding.weight.shape
    expected = sincos_2d(int(n**0.5), dim)
    torch.testing.assert_close(embedding.weight.detach(), expected, rtol=0, atol=0)
    assert embedding.weight.requires_grad  # a starting point: it trains with an unfrozen encoder
    with torch.no_grad():
        embedding.weight.add_(0.25)  # as after training
    policy.save_pretrained(tmp_path / "policy")
    loaded = type(policy).from_pretrained(str(tmp_path / "policy"))
    state = loaded.state_dict()
    key = next(k for k in state if k.endswith("embeddings.position_embedding.weight"))
    torch.testing.assert_close(state[key], expected + 0.25, rtol=0, atol=0)


def test_compile_model_compiles_the_tiny_pi0_as_lerobot_compiles_the_full_one(assets):
    _, policy, _, _ = make_tiny("pi0", SENSORS, assets, compile_model=True)
    for name in ("forward", "sample_actions"):
        method = getattr(policy.model, name)
        assert hasattr(method, "_torchdynamo_orig_callable"), name  # torch.compile's wrapper
    _, plain, _, _ = make_tiny("pi0", SENSORS, assets)
    assert not hasattr(plain.model.forward, "_torchdynamo_orig_callable")


def test_a_tiny_smolvla_checkpoint_loads_where_its_vlm_folder_is_missing(assets, tmp_path):
    """On another machine the tiny VLM folder named in the config is not there: loading writes it (the
    constructor only constructs) and the weights are the checkpoint's."""
    import shutil

    _, policy, _, _ = make_tiny("smolvla", SENSORS, assets)
    policy.save_pretrained(tmp_path / "policy")
    vlm_folder = policy.config.vlm_model_name
    shutil.rmtree(vlm_folder)
    loaded = type(policy).from_pretrained(tmp_path / "policy")
    for key, value in policy.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0, msg=key)
    assert (Path(vlm_folder) / "config.json").exists()


@pytest.mark.parametrize("backbone", ["smolvla", "pi0"])
@pytest.mark.parametrize("steps", [1, 7])
def test_denoising_steps_is_the_number_of_expert_passes_per_chunk(backbone, steps, assets, monkeypatch):
    """evaluate.py denoising_steps=N: each chunk is integrated in N steps of the action expert."""
    from omnivla.inference import set_denoising_steps

    _, policy, pre, _ = make_tiny(backbone, SENSORS, assets)
    policy.eval()
    passes = []
    denoise = policy.model.denoise_step
    monkeypatch.setattr(policy.model, "denoise_step", lambda *a, **k: passes.append(1) or denoise(*a, **k))
    set_denoising_steps(policy, steps)
    with torch.no_grad():
        policy.predict_action_chunk(pre(batch([*SENSORS, CAMERA], batch_size=1)))
    assert len(passes) == steps


@pytest.mark.parametrize("steps", [0, -2, 2.5, True, "4"])
def test_a_bad_denoising_step_count_is_named(steps, assets):
    from omnivla.inference import set_denoising_steps

    _, policy, _, _ = make_tiny("smolvla", SENSORS, assets)
    before = policy.config.num_steps
    with pytest.raises(ValueError, match=r"denoising_steps must be an integer of at least 1, got"):
        set_denoising_steps(policy, steps)
    assert policy.config.num_steps == before


def test_a_policy_without_a_flow_matching_step_count_is_named_and_reads_none():
    from types import SimpleNamespace

    from omnivla.inference import denoising_steps_of, set_denoising_steps

    act = SimpleNamespace(config=SimpleNamespace(type="act", chunk_size=10))
    assert denoising_steps_of(act) is None
    with pytest.raises(ValueError, match=r"denoising_steps: the checkpoint's policy \(act\) has none of"):
        set_denoising_steps(act, 4)

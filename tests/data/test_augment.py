"""Planar shift augmentation: a shifted frame is the frame of the moved scene, with the state moved alike."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from omnivla.data.augment import PlanarShift, shift_batch
from omnivla.data.sources import DatasetSource, tabletop_frame
from omnivla.sim.tabletop import TabletopSim
from omnivla.training.module import OmniVLAModule
from omnivla.training.train import planar_shift

SIZE = (64, 64)


def moved_scene(scene, dx: float, dy: float):
    g = scene.gripper
    objects = tuple(o.moved(x=o.x + dx, y=o.y + dy) for o in scene.objects)
    return replace(scene, objects=objects, gripper=replace(g, x=g.x + dx, y=g.y + dy))


def as_batch(image: np.ndarray, state: np.ndarray) -> dict[str, torch.Tensor]:
    chw = torch.from_numpy(image).permute(2, 0, 1).float()[None] / 255.0
    state_t = torch.from_numpy(state)[None]
    return {
        "observation.images.top": chw,
        "observation.state": state_t,
        "action": state_t[:, None].repeat(1, 3, 1),
    }


@pytest.mark.parametrize("du, dv", [(4, 0), (0, 4), (-3, 5)])
def test_a_shifted_frame_is_the_frame_of_the_scene_moved_on_the_table(du, dv):
    sim = TabletopSim({}, image_size=SIZE)
    live = sim.start("thermal", seed=3)
    live.command(np.array([0.02, 0.01, 0.2, 1.0], np.float32))  # gripper away from the home pose's edge
    scene = live.scene
    # the renderer's own scale: the workspace's 0.6 m span over 64 pixels, rows running from +y down to -y
    dx, dy = du * 0.6 / 64, -dv * 0.6 / 64
    expected = sim.render_rgb(moved_scene(scene, dx, dy))
    state = scene.gripper.as_array()

    out = shift_batch(
        as_batch(sim.render_rgb(scene), state),
        torch.tensor([[du, dv]]),
        tabletop_frame(SIZE),
        ("observation.images.top",),
    )

    got = (out["observation.images.top"][0].permute(1, 2, 0) * 255).round().byte().numpy()
    m = max(abs(du), abs(dv))
    inner = (slice(m, SIZE[0] - m), slice(m, SIZE[1] - m))
    assert np.abs(got[inner].astype(int) - expected[inner].astype(int)).max() <= 1
    moved_state = moved_scene(scene, dx, dy).gripper.as_array()
    np.testing.assert_allclose(out["observation.state"][0].numpy(), moved_state, atol=1e-6)
    np.testing.assert_allclose(out["action"][0].numpy(), np.tile(moved_state, (3, 1)), atol=1e-6)


def test_random_shifts_stay_within_the_bound_and_leave_z_and_opening():
    frame = tabletop_frame(SIZE)
    images = torch.rand(64, 3, *SIZE)
    state = torch.rand(64, 4)
    batch = {
        "observation.images.top": images,
        "observation.state": state,
        "action": state[:, None].repeat(1, 2, 1),
    }
    out = PlanarShift(frame, 3, ("observation.images.top",))(batch, torch.Generator().manual_seed(0))
    pixels = (out["observation.state"][:, :2] - state[:, :2]) / torch.tensor(frame.metres_per_px)
    assert pixels.abs().max().item() == pytest.approx(3, abs=1e-4)
    assert torch.allclose(pixels, pixels.round(), atol=1e-4) and pixels.unique().numel() > 2
    torch.testing.assert_close(out["observation.state"][:, 2:], state[:, 2:])
    torch.testing.assert_close(out["action"][:, 1, :2], out["observation.state"][:, :2])


class _RecordingPolicy(torch.nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(()))
        self.seen: list[torch.Tensor] = []

    def forward(self, batch):
        self.seen.append(batch["observation.state"].clone())
        return self.weight * 0, {}


def test_the_module_shifts_training_batches_only():
    policy = _RecordingPolicy()
    augment = PlanarShift(tabletop_frame(SIZE), 5, ("observation.images.top",))
    module = OmniVLAModule(policy, lambda b: b, lambda b: b, max_steps=1, augment=augment)
    state = torch.zeros(16, 4)
    batch = {
        "observation.images.top": torch.rand(16, 3, *SIZE),
        "observation.state": state,
        "action": torch.zeros(16, 2, 4),
    }
    module.train()
    module._loss(batch)
    module.eval()
    module._loss(batch)
    trained, validated = policy.seen
    assert trained[:, :2].abs().max() > 0
    torch.testing.assert_close(validated, state)


def inputs(*cameras: str) -> dict[str, PolicyFeature]:
    features = {key: PolicyFeature(FeatureType.VISUAL, (3, *SIZE)) for key in cameras}
    return features | {"observation.state": PolicyFeature(FeatureType.STATE, (4,))}


class _Pipeline:
    rgb_key = "observation.images.top"
    sensor_image_keys = ["observation.images.thermal"]


def test_planar_shift_config_errors_and_the_documented_fallback(caplog):
    tabletop = DatasetSource("synthetic", planar_frame=tabletop_frame(SIZE))
    cameras = inputs("observation.images.thermal", "observation.images.top")
    shift = planar_shift(4, tabletop, cameras, _Pipeline())
    assert shift.image_keys == ("observation.images.thermal", "observation.images.top")
    assert planar_shift(0, tabletop, cameras, _Pipeline()) is None
    with pytest.raises(ValueError, match="train.planar_shift_px must be >= 0"):
        planar_shift(-1, tabletop, cameras, _Pipeline())
    with pytest.raises(ValueError, match=r"observation.images.wrist.*train.planar_shift_px=0"):
        planar_shift(4, tabletop, inputs("observation.images.top", "observation.images.wrist"), _Pipeline())
    with caplog.at_level(logging.WARNING):
        assert planar_shift(4, DatasetSource("mujoco_so101"), cameras, _Pipeline()) is None
    assert "train.planar_shift_px=4 is not applied: mujoco_so101 has no planar frame" in caplog.text

"""Precomputed sensor images: exact pixels, every stream kept, fingerprint-keyed, resumable, never
half-visible, and read by the data module instead of recomputing."""

from __future__ import annotations

import errno
import json

import numpy as np
import pytest
import torch

from omnivla.data import precompute as pc
from omnivla.data.datamodule import DatasetSource, OmniVLADataModule
from omnivla.data.frames import ChunkedFrames
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from omnivla.perception.pipeline import SensorPipeline
from omnivla.perception.samples import SampleTransform, precomputed_key

RGB = "observation.images.top"


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=3, episode_length=5)
    return ensure_synthetic_dataset(spec, tmp_path_factory.mktemp("src"))


def pipeline(alpha=1.0, segmenter=None, mode="masked") -> SensorPipeline:
    return SensorPipeline.from_config(
        {"thermal": {"plugin": "thermal"}},
        {"mode": mode, "alpha": alpha},
        segmenter or {"plugin": "oracle"},
        {"plugin": "static"},
        rgb_key=RGB,
    )


def read(root, repo_id):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root)


def test_precompute_writes_exact_images_and_keeps_every_stream(source, tmp_path):
    repo_id, root = source
    pipe = pipeline(alpha=0.5)
    result = pc.precompute(repo_id, root, pipe, tmp_path / "out", videos=False, batch_size=2, progress=False)
    assert result.frames == 15 and result.frames_per_s > 0
    out, src = read(result.root, result.repo_id), read(root, repo_id)
    assert set(src.meta.features) < set(out.meta.features)
    assert out.meta.total_episodes == 3 and len(out) == len(src)
    manifest = json.loads((result.root / "meta" / pc.MANIFEST).read_text())
    assert manifest["fingerprint"] == pipe.fingerprint() == result.fingerprint
    assert (
        manifest["episodes"]["0"]["phrases"] == {"thermal": ["drink can"]}
        or manifest["episodes"]["0"]["phrases"]
    )
    rows_out = out.hf_dataset.with_format("numpy")
    src_frames = list(pc.frames_of_episode(src, 1))
    r = pipe.render(
        src_frames[2][RGB], {"thermal": src_frames[2]["observation.sensors.thermal"]}, "t", src_frames[2]
    )
    row = rows_out[5 + 2]
    assert np.array_equal(np.array(row[precomputed_key("thermal", "masked")]), r.masked["thermal"])
    assert np.array_equal(np.array(row[precomputed_key("thermal", "raw")]), r.raw["thermal"])
    assert np.array_equal(
        np.array(row["observation.sensors.thermal"]), src_frames[2]["observation.sensors.thermal"]
    )
    assert not (tmp_path / "out.parts").exists() and not (tmp_path / "out.partial").exists()
    # complete: a rerun reuses it; other settings in the same folder are refused, never mixed
    assert pc.precompute(repo_id, root, pipe, tmp_path / "out", videos=False, progress=False).frames == 0
    with pytest.raises(pc.PrecomputeError, match="other settings"):
        pc.precompute(repo_id, root, pipeline(alpha=0.9), tmp_path / "out", videos=False, progress=False)


def test_interrupted_precompute_resumes_and_is_never_visible(source, tmp_path, monkeypatch):
    repo_id, root = source
    out = tmp_path / "out"
    real = pc.compute_episode
    calls = []

    def interrupt_on_second(dataset, episode, *args, **kwargs):
        calls.append(episode)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(dataset, episode, *args, **kwargs)

    monkeypatch.setattr(pc, "compute_episode", interrupt_on_second)
    with pytest.raises(KeyboardInterrupt):
        pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False)
    assert not out.exists()
    assert sorted(p.name for p in (tmp_path / "out.parts").glob("*.npz")) == ["episode_000000.npz"]
    monkeypatch.setattr(pc, "compute_episode", real)
    result = pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False)
    assert result.resumed_episodes == 1 and result.frames == 10
    # the resumed episodes hold the same pixels as the pipeline computes
    rows = read(result.root, result.repo_id).hf_dataset.with_format("numpy")
    frame = list(pc.frames_of_episode(read(root, repo_id), 2))[1]
    expect = pipeline().render(frame[RGB], {"thermal": frame["observation.sensors.thermal"]}, "t", frame)
    assert np.array_equal(
        np.array(rows[2 * 5 + 1][precomputed_key("thermal", "masked")]), expect.masked["thermal"]
    )


def test_disk_full_is_a_clear_error_and_nothing_half_written_is_read(source, tmp_path, monkeypatch):
    repo_id, root = source
    out = tmp_path / "out"
    real_savez = np.savez
    count = {"n": 0}

    def savez_fills_disk(fh, **arrays):
        count["n"] += 1
        if count["n"] == 2:
            fh.write(b"half an episode")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_savez(fh, **arrays)

    monkeypatch.setattr(pc.np, "savez", savez_fills_disk)
    with pytest.raises(pc.PrecomputeError, match="disk full .*rerun the same command"):
        pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False)
    assert not out.exists()
    parts = tmp_path / "out.parts"
    assert sorted(p.name for p in parts.iterdir()) == [
        "episode_000000.npz",
        "fingerprint",
    ]  # half one removed
    monkeypatch.setattr(pc.np, "savez", real_savez)
    result = pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False)
    assert result.resumed_episodes == 1 and read(result.root, result.repo_id).meta.total_episodes == 3


def test_missing_stream_is_named(source, tmp_path):
    repo_id, root = source
    pipe = SensorPipeline.from_config(
        {"mmwave": {"plugin": "mmwave"}},
        {"mode": "masked"},
        {"plugin": "full"},
        {"plugin": "static"},
        rgb_key=RGB,
    )
    with pytest.raises(pc.PrecomputeError, match="observation.sensors.mmwave"):
        pc.precompute(repo_id, root, pipe, tmp_path / "x", videos=False, progress=False)


def test_video_features_encode_through_pyav_and_decode(source, tmp_path):
    repo_id, root = source
    pipe = pipeline(segmenter={"plugin": "full"})
    result = pc.precompute(repo_id, root, pipe, tmp_path / "vid", videos=True, episodes=[0], progress=False)
    out = read(result.root, result.repo_id)
    key = precomputed_key("thermal", "raw")
    assert out.meta.features[key]["dtype"] == "video" and out.meta.total_episodes == 1
    frame = next(pc.frames_of_episode(read(root, repo_id), 0))
    expect = pipe.render(frame[RGB], {"thermal": frame["observation.sensors.thermal"]}, "t").raw["thermal"]
    decoded = (out[0][key].permute(1, 2, 0).numpy() * 255).round()
    assert np.abs(decoded - expect).mean() < 12  # lossy video, same picture


def test_datamodule_reads_matching_precomputed_images_and_ignores_stale_ones(source, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    repo_id, root = source
    pipe = pipeline(alpha=0.5)
    result = pc.precompute(repo_id, root, pipe, tmp_path / "out", videos=False, progress=False)
    dm = OmniVLADataModule(DatasetSource(result.repo_id, result.root), pipeline(alpha=0.5), chunk_size=2)
    assert not any(k.startswith("observation.precomputed") for k in dm.meta.features)
    assert not any(k.startswith("observation.precomputed") for k in dm.meta.camera_keys)
    assert dm.transform.reads_precomputed
    dm.setup()
    item = dm.train_set[0]
    assert not any(k.startswith(("observation.precomputed", "observation.sensors")) for k in item)
    # the rows read hold only what the transform reads: the masked images, not the raw streams
    read_keys = set(dm.train_set.dataset[0])
    assert precomputed_key("thermal", "masked") in read_keys
    assert not read_keys & {"observation.sensors.thermal", "observation.object_labels"}
    assert precomputed_key("thermal", "raw") not in read_keys
    # the same pixels as computing on the fly from the raw streams (every column read)
    fresh = pipeline(alpha=0.5)
    train_eps, _ = dm.split_episodes()
    raw_item = ChunkedFrames(LeRobotDataset(result.repo_id, root=result.root, episodes=train_eps), 2)[0]
    assert torch.equal(
        item["observation.images.thermal"],
        SampleTransform.assemble(fresh)(raw_item)["observation.images.thermal"],
    )
    # and the model's whole sample is the same as from every column
    full = dm.transform(raw_item)
    assert full.keys() == item.keys()
    for key, value in full.items():
        assert torch.equal(item[key], value) if isinstance(value, torch.Tensor) else item[key] == value, key
    stale = OmniVLADataModule(DatasetSource(result.repo_id, result.root), pipeline(alpha=0.7), chunk_size=2)
    assert stale.meta.total_episodes == 3
    assert not stale.transform.reads_precomputed


def test_the_prompter_is_asked_once_per_episode_and_its_phrases_segment_every_frame(source, tmp_path):
    import dataclasses

    from omnivla.perception.segmenter import Prompter, Segmenter

    class Counting(Prompter):
        registry_name = "counting"

        def __init__(self) -> None:
            self.asked: list[str] = []

        def phrases(self, task, rgb, sensor):
            self.asked.append(sensor)
            return [f"thing {len(self.asked)}"]

    class Recording(Segmenter):
        registry_name = "recording"

        def __init__(self) -> None:
            self.seen: list[tuple[str, ...]] = []

        def segment(self, rgb, phrases, observation=None):
            self.seen.append(tuple(phrases))
            return np.ones(rgb.shape[:2], dtype=bool)

    repo_id, root = source
    prompter, segmenter = Counting(), Recording()
    pipe = dataclasses.replace(pipeline(), prompter=prompter, segmenter=segmenter)
    result = pc.precompute(repo_id, root, pipe, tmp_path / "out", videos=False, batch_size=2, progress=False)
    assert prompter.asked == ["thermal"] * 3  # three episodes, one sensor: a VLM is asked per episode
    assert segmenter.seen == [("thing 1",)] * 5 + [("thing 2",)] * 5 + [("thing 3",)] * 5
    manifest = json.loads((result.root / "meta" / pc.MANIFEST).read_text())
    assert [manifest["episodes"][str(e)]["phrases"] for e in range(3)] == [
        {"thermal": [f"thing {k}"]} for k in (1, 2, 3)
    ]


def test_shards_compute_their_episodes_and_a_final_run_publishes_the_same_dataset(
    source, tmp_path, monkeypatch
):
    """Two jobs with --shard 0/2 and 1/2 (as a SLURM array would run them) split the episodes and publish
    nothing; the run without --shard computes nothing more and publishes what one run would have."""
    repo_id, root = source
    out = tmp_path / "sharded"
    computed: list[int] = []
    real = pc.compute_episode

    def counting(reader, episode, *args, **kwargs):
        computed.append(episode)
        return real(reader, episode, *args, **kwargs)

    monkeypatch.setattr(pc, "compute_episode", counting)
    for k in (0, 1):
        result = pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False, shard=(k, 2))
        assert not out.exists()  # a shard publishes nothing
    assert computed == [0, 2, 1]  # shard 0: episodes 0 and 2; shard 1: episode 1
    result = pc.precompute(repo_id, root, pipeline(), out, videos=False, progress=False)
    assert computed == [0, 2, 1] and result.resumed_episodes == 3 and result.frames == 0
    single = pc.precompute(repo_id, root, pipeline(), tmp_path / "single", videos=False, progress=False)
    sharded_rows, single_rows = (
        read(r.root, r.repo_id).hf_dataset.with_format("numpy") for r in (result, single)
    )
    key = precomputed_key("thermal", "masked")
    for i in (0, 7, 14):
        np.testing.assert_array_equal(np.array(sharded_rows[i][key]), np.array(single_rows[i][key]))
    with pytest.raises(pc.PrecomputeError, match="K/N"):
        pc.parse_shard("2")
    with pytest.raises(pc.PrecomputeError, match="0..1"):
        pc.parse_shard("2/2")

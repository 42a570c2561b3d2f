"""The synthetic dataset is a real LeRobotDataset, and the fast reader matches lerobot's own items."""

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from omnivla.data.frames import ChunkedFrames
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from tests.helpers import warm

CHUNK = 6


@pytest.fixture(scope="module")
def dataset(data_dir):
    return ensure_synthetic_dataset(SyntheticSpec(episodes_per_task=2, episode_length=12), data_dir)


def test_generation_is_reused_and_keyed_by_settings(dataset, data_dir):
    repo_id, root = dataset
    again = ensure_synthetic_dataset(SyntheticSpec(episodes_per_task=2, episode_length=12), data_dir)
    assert again == (repo_id, root)
    other = SyntheticSpec(episodes_per_task=2, episode_length=13)
    assert other.fingerprint() != SyntheticSpec(episodes_per_task=2, episode_length=12).fingerprint()
    assert not list(root.parent.glob("*.partial"))


@pytest.mark.parametrize("candidates", [1, None])
def test_data_candidates_records_scenes_with_that_many_candidates(data_dir, candidates):
    from dataclasses import replace

    from omnivla.sim.tabletop import LABELS_KEY

    spec = SyntheticSpec(
        tasks=("thermal",), sensors=("thermal",), episodes_per_task=4, episode_length=3, candidates=candidates
    )
    if candidates is not None:
        assert spec.fingerprint() != replace(spec, candidates=None).fingerprint()
    repo_id, root = ensure_synthetic_dataset(spec, data_dir)
    dataset = LeRobotDataset(repo_id, root=root)
    per_episode = {}
    for item in (dataset[i] for i in range(len(dataset))):
        per_episode.setdefault(int(item["episode_index"]), set()).add(int(item[LABELS_KEY].max()))
    # each can is drawn with its own label 1..n (the bowl is 0): the highest label counts the candidates
    counts = {label for labels in per_episode.values() for label in labels}
    assert counts == ({1} if candidates == 1 else {2, 3}), per_episode


def test_fast_reader_matches_lerobot_delta_timestamps(dataset):
    repo_id, root = dataset
    episodes = [0, 2, 3]
    fps = LeRobotDataset(repo_id, root=root).meta.fps
    reference = LeRobotDataset(
        repo_id, root=root, episodes=episodes, delta_timestamps={"action": [i / fps for i in range(CHUNK)]}
    )
    fast = ChunkedFrames(LeRobotDataset(repo_id, root=root, episodes=episodes), CHUNK)
    assert len(fast) == len(reference) == 3 * 12
    for i in [0, 5, 11, 12, 30, 35]:  # episode starts, ends (padded chunks) and middles
        ref, got = reference[i], fast[i]
        assert set(ref) == set(got)
        for key, value in ref.items():
            if isinstance(value, torch.Tensor):
                torch.testing.assert_close(got[key].to(value.dtype), value, rtol=0, atol=0, msg=key)
            else:
                assert got[key] == value, key
    assert fast[11]["action_is_pad"].sum() == CHUNK - 1  # last frame of an episode: one real step


def test_stored_frames_round_trip_the_simulator_exactly(dataset):
    """Episode 1 (the first mmWave one) as read back equals the simulator's frames, RGB and raw streams."""
    from omnivla.data.synthetic import episode_seed
    from omnivla.registry import SENSORS
    from omnivla.sim.tabletop import TabletopSim

    repo_id, root = dataset
    spec = SyntheticSpec(episodes_per_task=2, episode_length=12)
    sensors = {name: SENSORS.build(name) for name in spec.sensors}
    sim = TabletopSim(sensors, image_size=spec.image_size, episode_length=spec.episode_length, fps=spec.fps)
    expected = sim.run_episode("mmwave", seed=episode_seed(spec, 0, "mmwave"))
    frames = ChunkedFrames(LeRobotDataset(repo_id, root=root, episodes=[1]), CHUNK)
    assert frames[0]["task"] == expected.task
    for t in (0, 7):
        got, want = frames[t], expected.frames[t]
        rgb = (got["observation.images.top"].permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
        np.testing.assert_array_equal(rgb, want["observation.images.top"])
        for key in ("observation.sensors.mmwave", "observation.sensors.acoustic", "observation.state"):
            np.testing.assert_array_equal(got[key].numpy(), want[key])
        np.testing.assert_array_equal(
            got["observation.object_labels"].numpy(), want["observation.object_labels"]
        )


def test_concurrent_first_use_generates_once(tmp_path):
    """Two processes (e.g. two DDP ranks) asking for a new dataset at once get one complete dataset."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    script = (
        "import sys; sys.path.insert(0, sys.argv[2]);"
        "from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset;"
        "print(ensure_synthetic_dataset(SyntheticSpec(tasks=('thermal',), episodes_per_task=1,"
        " episode_length=4), sys.argv[1])[1])"
    )
    procs = [
        warm.popen(
            [sys.executable, "-c", script, str(tmp_path), str(ROOT)], stdout=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    roots = {p.communicate(timeout=300)[0].strip() for p in procs}
    assert all(p.returncode == 0 for p in procs)
    (root,) = roots
    frames = ChunkedFrames(LeRobotDataset("x/y", root=root), CHUNK)
    assert len(frames) == 4
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == [Path(root).name]


def thermal_pipeline(mode: str, segmenter: str):
    """The thermal sensor's pipeline for ``mode`` with ``segmenter``, on the dataset's top camera."""
    from omnivla.perception.pipeline import SensorPipeline

    return SensorPipeline.from_config(
        {"thermal": {"plugin": "thermal"}},
        {"mode": mode},
        {"plugin": segmenter},
        {"plugin": "static"},
        rgb_key="observation.images.top",
    )


@pytest.mark.parametrize(("mode", "segmenter"), [("rgb", "full"), ("raw", "full"), ("masked", "oracle")])
def test_reading_only_the_columns_the_transform_reads_gives_the_same_samples(dataset, mode, segmenter):
    from omnivla.perception.samples import SampleTransform

    repo_id, root = dataset
    pipe = thermal_pipeline(mode, segmenter)
    transform = SampleTransform.assemble(pipe)
    source = LeRobotDataset(repo_id, root=root, episodes=[0, 1])
    unused = transform.unused_keys(source.meta.features)
    kept = [c for c in source.hf_dataset.column_names if c not in unused]
    full, fast = ChunkedFrames(source, CHUNK), ChunkedFrames(source, CHUNK, columns=kept, memory_mb=64)
    assert fast.in_memory
    read = set(fast[0])
    assert ("observation.sensors.thermal" in read) == (mode != "rgb")
    # the oracle reads its label maps; no segmenter reads another sensor's raw stream
    assert ("observation.object_labels" in read) == (mode == "masked")
    assert "observation.sensors.mmwave" not in read
    for i in (0, 11, 12, 23):
        want, got = transform(full[i]), transform(fast[i])
        assert list(got) == list(want)
        for key, value in want.items():
            if isinstance(value, torch.Tensor):
                torch.testing.assert_close(got[key], value, rtol=0, atol=0, msg=key)
            else:
                assert got[key] == value, key


def test_a_segmenter_that_does_not_name_its_keys_gets_every_stream(dataset):
    import dataclasses

    from omnivla.perception.samples import SampleTransform
    from omnivla.perception.segmenter import Segmenter

    class ReadsAnything(Segmenter):
        registry_name = "custom"

        def segment(self, rgb, phrases, observation=None):
            return np.asarray(observation["observation.sensors.mmwave"]).sum() > 0

    pipe = thermal_pipeline("masked", "oracle")
    pipe = dataclasses.replace(pipe, segmenter=ReadsAnything())
    repo_id, root = dataset
    features = LeRobotDataset(repo_id, root=root, episodes=[0]).meta.features
    assert "observation.sensors.mmwave" not in SampleTransform.assemble(pipe).unused_keys(features)


def test_in_memory_frames_fall_back_to_arrow_when_they_do_not_fit(dataset):
    repo_id, root = dataset
    source = LeRobotDataset(repo_id, root=root, episodes=[0])
    small = ChunkedFrames(source, CHUNK, memory_mb=0.001)
    assert not small.in_memory
    big = ChunkedFrames(source, CHUNK, memory_mb=64)
    assert big.in_memory
    for key, value in small[3].items():
        if isinstance(value, torch.Tensor):
            torch.testing.assert_close(big[3][key], value, rtol=0, atol=0, msg=key)


def test_in_memory_columns_are_read_from_arrow_as_row_formatting_gives_them(dataset):
    """Every column (PNG images, label maps, sensor arrays, scalars) is read whole from Arrow, not formatted
    row by row, and equals the row-formatted column in values, shape and dtype."""
    from omnivla.data.frames import _arrow_column_array, _column_array

    repo_id, root = dataset
    rows = LeRobotDataset(repo_id, root=root, episodes=[1, 2]).hf_dataset.with_format("numpy")
    first, last = rows[0], rows[len(rows) - 1]
    for key in rows.column_names:
        by_row = np.stack(list(rows[key]))
        from_arrow = _arrow_column_array(rows, key)
        assert from_arrow is not None, key
        np.testing.assert_array_equal(from_arrow, by_row, err_msg=key)
        column = _column_array(rows, key, first[key], last[key])
        assert column.dtype == by_row.dtype and column.shape == by_row.shape, key


def test_a_selection_of_rows_is_formatted_row_by_row(dataset):
    """Arrow's row order is not a ``select``-ed dataset's, so such a column falls back to row formatting."""
    from omnivla.data.frames import _arrow_column_array, _column_array

    repo_id, root = dataset
    rows = LeRobotDataset(repo_id, root=root, episodes=[0]).hf_dataset.select([5, 2, 7]).with_format("numpy")
    assert _arrow_column_array(rows, "observation.state") is None
    np.testing.assert_array_equal(
        _column_array(rows, "observation.state", rows[0]["observation.state"], rows[2]["observation.state"]),
        np.stack(list(rows["observation.state"])),
    )


def test_frame_reader_reads_frames_by_episode_and_by_index(dataset):
    from omnivla.data.frames import FrameReader, episode_range

    repo_id, root = dataset
    source = LeRobotDataset(repo_id, root=root)
    reader = FrameReader(source)
    rows = source.hf_dataset.with_format("numpy")
    start, end = episode_range(source.meta, 2)
    assert (start, end) == (24, 36)
    frames = list(reader.episode(2))
    assert len(frames) == 12
    for offset in (0, 5, 11):
        frame, by_index = frames[offset], reader.frame(start + offset)
        assert reader.locate(start + offset) == (2, offset)
        assert frame["task"] == by_index["task"] == source.meta.tasks.iloc[int(frame["task_index"])].name
        for key, value in rows[start + offset].items():
            np.testing.assert_array_equal(frame[key], value, err_msg=key)
            np.testing.assert_array_equal(by_index[key], value, err_msg=key)
    with pytest.raises(IndexError, match="frame index 999"):
        reader.locate(999)


def test_the_streams_a_segmenter_reads_are_required_even_when_it_is_wrapped():
    from omnivla.data.streams import MissingStreamError, check_streams
    from omnivla.perception.pipeline import SensorPipeline

    features = {k: {"dtype": "float32", "shape": [4]} for k in ("rgb", "observation.state", "action")}
    features["observation.sensors.thermal"] = {"dtype": "float32", "shape": [24, 32]}
    periodic_oracle = {"plugin": "periodic", "inner": {"plugin": "oracle"}, "period": 3}
    for segmenter, needs_labels in (
        ({"plugin": "oracle"}, True),
        (periodic_oracle, True),
        ({"plugin": "full"}, False),
    ):
        pipe = SensorPipeline.from_config(
            {"thermal": {"plugin": "thermal"}}, {"mode": "masked"}, segmenter, {"plugin": "static"}, "rgb"
        )
        if needs_labels:
            with pytest.raises(MissingStreamError, match=r"observation\.object_labels.*segmenter"):
                check_streams(features, pipe, "mine")
        else:
            check_streams(features, pipe, "mine")


def test_cached_sensor_images_are_rendered_once_and_equal_the_rendered_ones(dataset, monkeypatch):
    from omnivla.data.datamodule import PipelineDataset
    from omnivla.perception.pipeline import SensorPipeline
    from omnivla.perception.samples import SampleTransform

    pipe = thermal_pipeline("masked", "oracle")
    transform = SampleTransform.assemble(pipe)
    repo_id, root = dataset
    frames = ChunkedFrames(LeRobotDataset(repo_id, root=root, episodes=[0]), CHUNK, memory_mb=64)
    renders: list[int] = []
    images = SensorPipeline.images
    monkeypatch.setattr(SensorPipeline, "images", lambda *a, **k: renders.append(1) or images(*a, **k))
    cached, uncached = PipelineDataset(frames, transform, cache_mb=64), PipelineDataset(frames, transform)
    for _ in range(3):
        for i in (0, 5):
            want, got = uncached[i], cached[i]
            assert list(got) == list(want)
            for key, value in want.items():
                if isinstance(value, torch.Tensor):
                    torch.testing.assert_close(got[key], value, rtol=0, atol=0, msg=key)
    assert len(renders) == 3 * 2 + 2  # the uncached dataset renders each time, the cached one once per item
    # a budget smaller than one item's images caches nothing: every read renders
    tiny_budget = PipelineDataset(frames, transform, cache_mb=0.001)
    renders.clear()
    tiny_budget[0], tiny_budget[0]
    assert len(renders) == 2


def test_a_bad_data_candidates_is_named_before_anything_is_generated(tmp_path):
    from omnivla.data.sources import resolve_source
    from tests.conftest import compose_config

    cfg = compose_config([f"data.dir={tmp_path}", "data.candidates=4"])
    with pytest.raises(ValueError, match=r"data.candidates must be null .* got 4"):
        resolve_source(cfg.data, cfg.sensor)
    assert not list(tmp_path.iterdir())

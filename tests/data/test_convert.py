"""Per-frame sensor files + a recorded LeRobotDataset -> one dataset with the raw sensor streams."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.data.convert import SensorFilesError, add_sensor_streams
from omnivla.registry import SENSORS

LENGTHS = (3, 2)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A user's recording without sensors: RGB camera, state, action, task."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("rec") / "rec"
    features = {
        "observation.images.top": {
            "dtype": "image",
            "shape": (16, 16, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
        "action": {"dtype": "float32", "shape": (2,), "names": None},
    }
    ds = LeRobotDataset.create("user/rec", fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for length in LENGTHS:
        for _ in range(length):
            ds.add_frame(
                {
                    "observation.images.top": rng.integers(0, 256, (16, 16, 3), dtype=np.uint8),
                    "observation.state": rng.standard_normal(2).astype(np.float32),
                    "action": rng.standard_normal(2).astype(np.float32),
                    "task": "pick the can",
                }
            )
        ds.save_episode()
    ds.finalize()
    return root


def sensors():
    return {"thermal": SENSORS.build("thermal"), "mmwave": SENSORS.build("mmwave")}


def write_files(folder, lengths=LENGTHS, drop=None, shape=None):
    rng = np.random.default_rng(1)
    s = sensors()
    mm_shape = s["mmwave"].raw_spec().shape[:-1]
    frames = []
    for e, length in enumerate(lengths):
        (folder / f"episode_{e:06d}").mkdir(parents=True)
        for i in range(length):
            arrays = {
                "thermal": (20 + 5 * rng.random(shape or (24, 32))).astype(np.float32),
                "mmwave": (rng.standard_normal(mm_shape) + 1j * rng.standard_normal(mm_shape)).astype(
                    np.complex64
                ),
            }
            arrays.pop(drop, None)
            np.savez(folder / f"episode_{e:06d}" / f"frame_{i:06d}.npz", **arrays)
            frames.append(arrays)
    return frames


def test_converter_adds_streams_and_keeps_the_recording(recorded, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    frames = write_files(tmp_path / "sensors")
    out = add_sensor_streams("user/rec", recorded, tmp_path / "sensors", sensors(), tmp_path / "out")
    ds, src = LeRobotDataset("user/rec_sensors", root=out), LeRobotDataset("user/rec", root=recorded)
    assert ds.meta.features["observation.sensors.mmwave"]["shape"] == tuple(
        sensors()["mmwave"].raw_spec().shape
    )
    assert ds.meta.total_episodes == 2 and len(ds) == 5
    rows, src_rows = ds.hf_dataset.with_format("numpy"), src.hf_dataset.with_format("numpy")
    s = sensors()
    for i in (0, 4):
        assert np.array_equal(np.array(rows[i]["observation.sensors.thermal"]), frames[i]["thermal"])
        stored = np.array(rows[i]["observation.sensors.mmwave"])
        assert np.array_equal(s["mmwave"].from_storage(stored), frames[i]["mmwave"])
        assert np.array_equal(
            np.array(rows[i]["observation.images.top"]), np.array(src_rows[i]["observation.images.top"])
        )
    assert not (tmp_path / "out.partial").exists()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lengths": (3,)}, "1 episode_\\* folders, the dataset 2"),
        ({"lengths": (3, 3)}, "episode_000001 has 3 frame_\\*.npz files, the episode 2"),
        ({"drop": "mmwave"}, "frame_000000.npz has no array 'mmwave'"),
        ({"shape": (12, 16)}, "array 'thermal' has shape \\(12, 16\\)"),
    ],
)
def test_converter_errors_name_the_file_key_and_shape(recorded, tmp_path, kwargs, match):
    write_files(tmp_path / "sensors", **kwargs)
    with pytest.raises(SensorFilesError, match=match):
        add_sensor_streams("user/rec", recorded, tmp_path / "sensors", sensors(), tmp_path / "out")
    assert not (tmp_path / "out").exists()

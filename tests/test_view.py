"""python -m omnivla.view: an episode's frames in rerun, each sensor's heatmap, mask and sensor-masked image
exactly as the pipeline renders them, and a .rrd file rerun reads."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from omnivla.data.frames import FrameReader
from omnivla.data.synthetic import SyntheticSpec, ensure_synthetic_dataset
from omnivla.perception.pipeline import SensorPipeline
from omnivla.view import log_episode, main
from tests.conftest import ROOT, TINY_DATA
from tests.helpers import warm

RGB = "observation.images.top"


class Recorder(SimpleNamespace):
    """Stands in for the rerun module: each logged archetype kept as (kind, array), entity path -> frame."""

    def __init__(self) -> None:
        super().__init__(frame=None, logged=[])
        for kind in ("Image", "SegmentationImage", "Scalars", "TextDocument"):
            setattr(self, kind, lambda value, kind=kind: (kind, np.asarray(value)))

    def set_time(self, timeline, sequence):
        self.frame = sequence

    def log(self, path, archetype, static=False):
        self.logged.append((path, None if static else self.frame, archetype))


def test_an_episode_is_logged_frame_by_frame_with_the_pipelines_pixels(tmp_path):
    spec = SyntheticSpec(tasks=("thermal",), sensors=("thermal",), episodes_per_task=1, episode_length=4)
    repo_id, root = ensure_synthetic_dataset(spec, tmp_path)
    pipeline = SensorPipeline.from_config(
        {"thermal": {"plugin": "thermal"}},
        {"mode": "masked"},
        {"plugin": "oracle"},
        {"plugin": "static"},
        RGB,
    )
    reader = FrameReader(LeRobotDataset(repo_id, root=root))
    recorder = Recorder()
    assert log_episode(recorder, reader, 0, pipeline) == 4
    per_frame = [p for p, f, _ in recorder.logged if f == 2]
    assert per_frame == [
        "camera/rgb",
        "sensors/thermal/heatmap",
        "sensors/thermal/mask",
        "sensors/thermal/masked",
        "observation/state",
        "action",
    ]
    frame = list(reader.episode(0))[2]
    expected = pipeline.render(frame[RGB], pipeline.raw_frames(frame), frame["task"], frame)
    logged = {p: a for p, f, a in recorder.logged if f == 2}
    assert logged["sensors/thermal/masked"][0] == "Image"
    np.testing.assert_array_equal(logged["sensors/thermal/masked"][1], expected.masked["thermal"])
    np.testing.assert_array_equal(
        logged["sensors/thermal/mask"][1], expected.masks["thermal"].astype(np.uint8)
    )
    np.testing.assert_array_equal(logged["sensors/thermal/heatmap"][1], expected.raw["thermal"])
    np.testing.assert_allclose(logged["observation/state"][1], frame["observation.state"])


def test_the_command_writes_a_recording_rerun_reads(data_dir, tmp_path):
    path = tmp_path / "episode.rrd"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONPATH": str(ROOT), "RERUN_ANALYTICS": "0"}
    command = [
        sys.executable,
        "-m",
        "omnivla.view",
        "preset=smoke",
        f"data.dir={data_dir}",
        *TINY_DATA,
        "--episode",
        "1",
        "--save",
        str(path),
    ]
    done = warm.run(command, capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    printed = subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), "rerun"), "rrd", "print", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    for entity in ("camera/rgb", "sensors/thermal/heatmap", "sensors/thermal/masked", "observation/state"):
        assert entity in printed.stdout + printed.stderr, entity


def test_an_episode_the_dataset_lacks_is_named(data_dir, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    with pytest.raises(SystemExit, match=r"--episode 999: the dataset has episodes 0\.\.\d+"):
        main(["preset=smoke", f"data.dir={data_dir}", *TINY_DATA, "--episode", "999", "--save", "x.rrd"])

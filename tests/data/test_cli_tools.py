"""The preview and precompute commands, driven by train.py's Hydra overrides."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from omnivla import preview
from omnivla.data import precompute as pc

DATA = ["data.tasks=[thermal]", "data.sensors=[thermal]", "data.episodes_per_task=2", "data.episode_length=3"]


@pytest.fixture(scope="module")
def data_args(tmp_path_factory):
    return [f"data.dir={tmp_path_factory.mktemp('cli')}", *DATA]


def test_preview_writes_one_labelled_sheet_per_sensor(data_args, tmp_path):
    paths = preview.main(["--frames", "3", "--out", str(tmp_path), *data_args, "segmenter=boxes"])
    assert [p.name for p in paths] == ["preview_thermal.png"]
    sheet = cv2.cvtColor(cv2.imread(str(paths[0])), cv2.COLOR_BGR2RGB)
    tile = 64 * preview.SCALE
    assert sheet.shape == (18 + 3 * (tile + 4), 4 * (tile + 4), 3)
    # the mask column is the configured box: white in the centre, black in the corner
    y0, x0 = 18, 2 * (tile + 4)
    assert (sheet[y0 + tile // 2, x0 + tile // 2] == 255).all() and (sheet[y0 + 5, x0 + 5] == 0).all()
    with pytest.raises(ValueError, match="--frames"):
        preview.main(["--frames", "0", "--out", str(tmp_path), *data_args])


def test_precompute_command_composes_train_config(data_args, tmp_path, capsys):
    result = pc.main(["--images", "--out", str(tmp_path / "pre"), *data_args, "representation.alpha=0.5"])
    assert result.frames == 6 and (tmp_path / "pre" / "meta" / pc.MANIFEST).exists()
    assert "frames/s" in capsys.readouterr().out
    assert result.fingerprint != pc.main(["--images", "--out", str(tmp_path / "b"), *data_args]).fingerprint
    assert np.isfinite(result.frames_per_s)

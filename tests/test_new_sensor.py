"""A new sensor takes one plugin file and one YAML, nothing else: a depth camera in a temporary package,
registered through the ``omnivla.plugins`` entry point and configured by a YAML on Hydra's search path,
is simulated on the tabletop, trained on for a step and exported, with no edit of the repository."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.conftest import ROOT, TINY_DATA

DEPTH_PLUGIN = '''
"""A down-looking depth camera over the tabletop: metres from the camera to the nearest surface."""
import numpy as np

from omnivla.registry import SENSORS
from omnivla.sensors.base import RawSpec, SensorMap
from omnivla.sensors.calibrated import CalibratedSensor
from omnivla.sensors.calibration import load_calibration
from omnivla.sensors.colormaps import FixedColormap
from omnivla.sensors.scene import Scene


@SENSORS.register("depth_probe")
class DepthCamera(CalibratedSensor):
    unit = "m"

    def __init__(self, rows=16, cols=16, height_m=0.8, vmin=0.6, vmax=0.8, calibration=None):
        self.rows, self.cols, self.height_m = int(rows), int(cols), float(height_m)
        self.cmap = FixedColormap(float(vmin), float(vmax), "inferno")
        whole = {"rotation_deg": 0.0, "crop": [0, 0, 1, 1]}  # it sees what the RGB camera sees
        self.calibration = load_calibration(calibration or whole, "depth")

    def raw_spec(self):
        return RawSpec((self.rows, self.cols))

    def preprocess(self, raw):
        return SensorMap(np.nan_to_num(np.asarray(raw, np.float32), nan=self.height_m), "m", "pixel")

    def simulate(self, scene: Scene):
        ws = scene.workspace
        xs = np.linspace(ws.xmin, ws.xmax, self.cols)
        ys = np.linspace(ws.ymax, ws.ymin, self.rows)
        gx, gy = np.meshgrid(xs, ys)
        top = np.zeros_like(gx)
        for obj in scene.by_height():
            top = np.where(obj.contains(gx, gy), obj.z_top, top)
        return (self.height_m - top).astype(np.float32)
'''


def test_a_sensor_from_an_entry_point_package_trains_with_no_repository_edit(data_dir, tmp_path):
    site = tmp_path / "site"
    (site / "depth_probe").mkdir(parents=True)
    (site / "depth_probe" / "__init__.py").write_text(DEPTH_PLUGIN)
    info = site / "depth_probe-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: depth-probe\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[omnivla.plugins]\ndepth = depth_probe\n")
    conf = tmp_path / "conf" / "sensor"
    conf.mkdir(parents=True)
    (conf / "depth.yaml").write_text("depth:\n  plugin: depth_probe\n  vmin: 0.6\n  vmax: 0.8\n")
    run = tmp_path / "run"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "PYTHONPATH": f"{site}{os.pathsep}{ROOT}"}
    args = [
        f"hydra.searchpath=[file://{tmp_path / 'conf'}]",
        "sensor=depth",
        "data.tasks=[thermal]",  # the tabletop's tasks are the paper's; the depth image rides along
        "preset=smoke",
        f"data.dir={data_dir}",
        *TINY_DATA,
        "train.batch_size=2",
        "train.max_steps=1",
        "logger=csv",
        f"hydra.run.dir={run}",
    ]
    out = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *args], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-4000:]
    config = json.loads((run / "policy" / "config.json").read_text())
    assert "observation.images.depth" in config["input_features"]
    assert config["omnivla_pipeline"]["sim_rigs"]["depth"]["plugin"] == "depth_probe"
    assert run.name and (run / "metrics.json").exists()

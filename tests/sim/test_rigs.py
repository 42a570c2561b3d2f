"""The sensor rig is the same from data to evaluation: simulated with the configured rigs, keyed by them
and by the simulation code, recorded in the checkpoint, checked against the data at start."""

from __future__ import annotations

import importlib.util
import sys
from types import SimpleNamespace

import pytest

from omnivla.data.sources import sensor_rigs
from omnivla.data.streams import StreamShapeError, check_streams
from omnivla.data.synthetic import SyntheticSpec, build_sensors
from omnivla.perception.pipeline import SensorPipeline
from omnivla.registry import SENSORS
from tests.conftest import compose_config


def _pipeline(cfg):
    return SensorPipeline.from_config(cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, "rgb")


def test_simulated_data_uses_the_configured_board(tmp_path):
    cfg = compose_config(["sensor=mmwave_iwr6843isk", "data.sensors=[thermal]"], tmp_path)
    names, rigs = sensor_rigs(cfg.data, cfg.sensor)
    simulated = build_sensors(SyntheticSpec(sensors=names, sensor_params=rigs))
    # TI IWR6843ISK: 3 TX x 4 RX; this config's chirp profile, 64 chirps of 256 samples (the board file's
    # values would pass trivially, so the shape is compared with the pipeline's sensor, built independently)
    assert simulated["mmwave"].raw_spec() == _pipeline(cfg).sensors["mmwave"].raw_spec()
    assert simulated["mmwave"].raw_spec().shape == (3, 4, 64, 256, 2)
    assert simulated["thermal"].raw_spec().shape == (24, 32)  # in data.sensors, not configured: defaults


def test_only_the_configured_sensors_are_simulated_by_default(tmp_path):
    """A thermal run's dataset records no radar cube or microphone samples it would never read."""
    for overrides, expected in [([], ("thermal",)), (["sensor=all"], ("thermal", "mmwave", "acoustic"))]:
        cfg = compose_config(overrides, tmp_path)
        assert sensor_rigs(cfg.data, cfg.sensor)[0] == expected, overrides


def test_configured_sensors_are_simulated_without_editing_the_data_config(tmp_path):
    cfg = compose_config(["sensor=all", "data.sensors=[thermal]", "sensor.acoustic.n_mics=4"], tmp_path)
    names, rigs = sensor_rigs(cfg.data, cfg.sensor)
    assert names == ("thermal", "mmwave", "acoustic")
    assert build_sensors(SyntheticSpec(sensors=names, sensor_params=rigs))["acoustic"].n_mics == 4
    assert "vmin" not in rigs["thermal"] and "calibration" not in rigs["acoustic"]  # display-only


def test_data_sensor_params_overlay_the_rig_and_name_an_unknown_sensor(tmp_path):
    cfg = compose_config(["+data.sensor_params.thermal.noise_c=0.5"], tmp_path)
    _, rigs = sensor_rigs(cfg.data, cfg.sensor)
    assert rigs["thermal"]["noise_c"] == 0.5
    cfg = compose_config(["+data.sensor_params.lidar.noise=1"], tmp_path)
    with pytest.raises(ValueError, match="sensor_params.*'lidar'"):
        sensor_rigs(cfg.data, cfg.sensor)


def test_dataset_key_covers_the_rig_and_the_simulation_code(tmp_path, monkeypatch):
    base = SyntheticSpec(sensors=("thermal",), sensor_params={"thermal": {"plugin": "thermal"}})
    other_rig = SyntheticSpec(
        sensors=("thermal",), sensor_params={"thermal": {"plugin": "thermal", "rows": 12}}
    )
    assert base.fingerprint() != other_rig.fingerprint()
    plugin = tmp_path / "probe_sensor.py"
    source = (
        "from omnivla.registry import SENSORS\n"
        "from omnivla_plugins.sensors.thermal import ThermalCamera\n"
        "@SENSORS.register('rig_probe')\n"
        "class Probe(ThermalCamera):\n"
        "    def simulate(self, scene):\n"
        "        return super().simulate(scene)\n"
    )
    plugin.write_text(source)
    spec = importlib.util.spec_from_file_location("probe_sensor", plugin)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "probe_sensor", module)
    if "rig_probe" not in SENSORS:
        spec.loader.exec_module(module)
    probe = SyntheticSpec(sensors=("probe",), sensor_params={"probe": {"plugin": "rig_probe"}})
    before = probe.fingerprint()
    plugin.write_text(source.replace("super().simulate(scene)", "super().simulate(scene) * 1.0"))
    assert probe.fingerprint() != before  # a changed simulate() is another dataset


def test_stream_of_another_shape_fails_at_start_naming_both(tmp_path):
    default = compose_config(["sensor=mmwave"], tmp_path)
    names, rigs = sensor_rigs(default.data, default.sensor)
    features = {
        sensor.raw_key: sensor.raw_spec().feature()
        for sensor in build_sensors(SyntheticSpec(sensors=names, sensor_params=rigs)).values()
    }
    features |= {k: {"dtype": "float32", "shape": [4]} for k in ("rgb", "observation.state", "action")}
    features["observation.object_labels"] = {"dtype": "uint8", "shape": [64, 64]}
    check_streams(features, _pipeline(default), "synthetic")  # the rig it was made with: fine
    isk = compose_config(["sensor=mmwave_iwr6843isk"], tmp_path)
    with pytest.raises(
        StreamShapeError, match=r"observation\.sensors\.mmwave.*\(3, 4, 16, 64, 2\).*\(3, 4, 64, 256, 2\)"
    ):
        check_streams(features, _pipeline(isk), "synthetic")


def test_evaluation_simulates_the_rig_recorded_in_the_checkpoint():
    from omnivla.eval.evaluate import simulated_sensors

    def policy(spec):
        return SimpleNamespace(policy=SimpleNamespace(config=SimpleNamespace(omnivla_pipeline=spec)))

    recorded = {"thermal": {"plugin": "thermal", "noise_c": 0.5, "rows": 12, "cols": 16}}
    sensors = simulated_sensors(policy({"sim_rigs": recorded}))
    assert (sensors["thermal"].noise_c, sensors["thermal"].raw_spec().shape) == (0.5, (12, 16))
    assert set(sensors) >= {"thermal", "mmwave", "acoustic"}  # the scene's other sensors at defaults
    # a checkpoint without recorded rigs (real data): its configured sensors' rigs
    configured = {"acoustic": {"plugin": "acoustic", "n_mics": 4, "vmin": -3.0}}
    assert simulated_sensors(policy({"sensor": configured}))["acoustic"].n_mics == 4

import sys
import textwrap

import pytest

from omnivla import registry
from omnivla.perception.pipeline import SensorPipeline, build_plugin
from omnivla.registry import BACKBONES, PROMPTERS, SEGMENTERS, SENSORS, UnknownPluginError
from tests.conftest import compose_config


def test_builtin_plugins_are_registered():
    assert {"thermal", "mmwave", "acoustic"} <= set(SENSORS.names())
    assert {"oracle", "full"} <= set(SEGMENTERS.names())
    assert {"smolvla", "pi0"} <= set(BACKBONES.names())
    assert "static" in PROMPTERS.names()


def test_unknown_name_lists_the_registered_names():
    with pytest.raises(UnknownPluginError) as err:
        SENSORS.build("lidar")
    message = str(err.value)
    assert "lidar" in message
    for name in ("thermal", "mmwave", "acoustic"):
        assert name in message


def test_missing_plugin_key_names_the_config_key():
    with pytest.raises(KeyError, match="sensor.thermal"):
        build_plugin(SENSORS, {"vmin": 0}, "sensor.thermal")


def test_double_registration_of_another_class_is_refused():
    with pytest.raises(ValueError, match="already registered"):

        @SEGMENTERS.register("full")
        class Other:  # noqa: F841
            pass


def test_out_of_tree_plugin_selected_by_config_override():
    thermal_cls = SENSORS.get("thermal")

    @SENSORS.register("test_hot_thermal")
    class HotThermal(thermal_cls):
        pass

    cfg = compose_config(["sensor.thermal.plugin=test_hot_thermal"])
    pipeline = SensorPipeline.from_config(
        cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, rgb_key=cfg.data.rgb_key
    )
    assert type(pipeline.sensors["thermal"]) is HotThermal


def test_entry_point_plugins_are_discovered(tmp_path, monkeypatch):
    dist = tmp_path / "omnivla_fake_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: omnivla-fake-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[omnivla.plugins]\nfake = omnivla_fake_plugin\n")
    (tmp_path / "omnivla_fake_plugin.py").write_text(
        textwrap.dedent(
            """
            from omnivla.perception.segmenter import Prompter
            from omnivla.registry import PROMPTERS

            @PROMPTERS.register("fake_entry_point")
            class FakePrompter(Prompter):
                def phrases(self, task, rgb, sensor):
                    return ["thing"]
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_loaded", False)
    try:
        assert PROMPTERS.build("fake_entry_point").phrases("t", None, "thermal") == ["thing"]
    finally:
        sys.modules.pop("omnivla_fake_plugin", None)


def test_data_sources_are_a_registry_and_an_unknown_kind_lists_them(tmp_path):
    from omnivla.data.sources import resolve_source
    from omnivla.registry import DATA_SOURCES, UnknownPluginError
    from tests.conftest import compose_config

    assert {"synthetic", "mujoco", "lerobot"} <= set(DATA_SOURCES.names())
    cfg = compose_config(["data.kind=hdf5"], tmp_path)
    with pytest.raises(UnknownPluginError, match="hdf5.*lerobot, mujoco, synthetic"):
        resolve_source(cfg.data, cfg.sensor)

"""Sensor streams aligned to the control tick: the latest complete frame (a flagged one never), its age at the
tick, stale past the limit; a failing or mismatched device is named; the audio window ends at the tick."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from omnivla.hardware.sources import LeptonSource, build_streams, check_fits
from omnivla.hardware.streams import FrameStream, Sample, SensorStreamError, WindowStream, align
from omnivla.registry import SENSORS


class ScriptedSource:
    """Frames ``(value, complete)`` one per read, ``period_s`` apart; raises ``fail`` when they run out."""

    def __init__(self, frames, period_s=0.0, fail: Exception | None = None, shape=(2, 2)) -> None:
        self.frames, self.period_s, self.fail, self.shape = list(frames), period_s, fail, shape
        self.description = "scripted /dev/fake0"
        self.started = False
        self.stopped = threading.Event()

    def start(self):
        self.started = True

    def read(self) -> Sample:
        time.sleep(self.period_s)
        if not self.frames:
            if self.fail is not None:
                raise self.fail
            self.stopped.wait(10)
            raise RuntimeError("stopped")
        value, complete = self.frames.pop(0)
        return Sample(np.full(self.shape, value, np.float32), time.monotonic(), complete)

    def stop(self):
        self.stopped.set()


def _drained(stream: FrameStream, reads: int) -> None:
    deadline = time.monotonic() + 2.0
    while stream.frames + stream.incomplete < reads and time.monotonic() < deadline:
        time.sleep(0.005)


def test_the_latest_complete_frame_is_used_and_a_flagged_one_never():
    stream = FrameStream("radar", ScriptedSource([(1, True), (2, True), (3, False)]))
    stream.start()
    _drained(stream, 3)
    aligned = align({"radar": stream}, {"radar": 1.0})
    assert aligned.natives["radar"][0, 0] == 2  # frame 3 lost a packet: frame 2 stays the latest
    assert stream.incomplete == 1 and stream.frames == 2
    stream.stop()


def test_age_is_measured_at_the_tick_and_a_stream_past_its_limit_is_flagged():
    stream = FrameStream("thermal", ScriptedSource([(1, True)]))
    stream.start()
    stream.wait_first(1.0)
    stamp = stream.latest().stamp
    fresh = align({"thermal": stream}, {"thermal": 0.3}, now=lambda: stamp + 0.1)
    late = align({"thermal": stream}, {"thermal": 0.3}, now=lambda: stamp + 0.5)
    assert fresh.ages["thermal"] == pytest.approx(0.1) and not fresh.stale["thermal"]
    assert late.ages["thermal"] == pytest.approx(0.5) and late.stale["thermal"]
    stream.stop()


def test_a_wall_clock_jump_changes_no_age(monkeypatch):
    """Stamps and ticks are time.monotonic(): an NTP step of the wall clock cannot make a frame stale."""
    stream = FrameStream("thermal", ScriptedSource([(1, True)]))
    stream.start()
    stream.wait_first(1.0)
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 3600.0)
    assert not align({"thermal": stream}, {"thermal": 0.5}).stale["thermal"]
    stream.stop()


def test_a_device_that_fails_is_named_at_the_next_tick():
    stream = FrameStream("thermal", ScriptedSource([(1, True)], fail=OSError("No such device")))
    stream.start()
    _drained(stream, 1)
    time.sleep(0.05)
    with pytest.raises(SensorStreamError, match=r"sensor 'thermal' \(scripted /dev/fake0\) failed: No such"):
        align({"thermal": stream}, {"thermal": 0.5})
    with pytest.raises(SensorStreamError, match="has not delivered a complete frame"):
        FrameStream("mmwave", ScriptedSource([])).latest()


class FakeAudio:
    """A ring-buffer driver stand-in: ``feed`` a block, ``window()`` the latest samples."""

    description = "fake mic array"

    def __init__(self) -> None:
        self.samples, self.last_block_at = np.zeros((0, 4), np.float32), None

    def feed(self, block: np.ndarray) -> None:
        self.samples, self.last_block_at = np.vstack([self.samples, block]), time.monotonic()

    def start(self):
        pass

    def window(self) -> np.ndarray:
        if len(self.samples) < 8:
            raise RuntimeError(f"{len(self.samples)} samples so far")
        return self.samples[-8:]

    def stop(self):
        pass


def test_the_audio_window_ends_at_the_latest_block_and_goes_stale_when_blocks_stop():
    audio = FakeAudio()
    stream = WindowStream("acoustic", audio)
    with pytest.raises(SensorStreamError, match="acoustic.*fake mic array.*0 samples"):
        stream.latest()
    signal = np.arange(48, dtype=np.float32).reshape(12, 4)
    audio.feed(signal[:6])
    audio.feed(signal[6:])
    aligned = align({"acoustic": stream}, {"acoustic": 0.05})
    np.testing.assert_array_equal(aligned.natives["acoustic"], signal[-8:])
    assert not aligned.stale["acoustic"]
    time.sleep(0.08)  # no block since: the device stalled
    assert align({"acoustic": stream}, {"acoustic": 0.05}).stale["acoustic"]


def test_a_driver_whose_frames_do_not_fit_the_plugin_is_named():
    plugin = SENSORS.build("thermal")  # the synthetic 24 x 32 raster
    stream = FrameStream("thermal", ScriptedSource([(20.0, True)], shape=(120, 160)))
    stream.start()
    stream.wait_first(1.0)
    with pytest.raises(
        SensorStreamError, match=r"sensor 'thermal'.*scripted /dev/fake0.*\(120, 160\).*sensor.thermal"
    ):
        check_fits("thermal", stream, plugin)
    stream.stop()


def test_a_lepton_through_its_stream_gives_the_plugins_frame():
    from tests.drivers.test_lepton import ReplayCapture, _lepton_frames

    class LiveCapture(ReplayCapture):  # a camera streaming at its 8.7 Hz
        def read(self):
            time.sleep(1 / 8.7)
            return True, native

    plugin, native = _lepton_frames(telemetry_rows=2)
    source = LeptonSource(0, telemetry_rows=2, capture=lambda device: LiveCapture([]))
    stream = FrameStream("thermal", source)
    stream.start()
    stream.wait_first(1.0)
    check_fits("thermal", stream, plugin)
    np.testing.assert_array_equal(stream.latest().native, native)
    stream.stop()


def test_driver_configuration_errors_name_the_key():
    plugins = {"thermal": SENSORS.build("thermal")}
    with pytest.raises(ValueError, match=r"drivers.thermal: no driver configured"):
        build_streams({}, plugins, robot=None)
    with pytest.raises(ValueError, match=r"drivers.thermal.type: unknown 'flir9'"):
        build_streams({"thermal": {"type": "flir9"}}, plugins, robot=None)
    with pytest.raises(ValueError, match=r"drivers.thermal.type=sim: robot .* has no simulated sensors"):
        build_streams({"thermal": {"type": "sim"}}, plugins, robot=object())
    with pytest.raises(ValueError, match=r"drivers.thermal \(lepton\): .*unexpected keyword argument 'fps'"):
        build_streams({"thermal": {"type": "lepton", "fps": 9}}, plugins, robot=None)
    with pytest.raises(ValueError, match=r"drivers.mmwave.cfg: not set"):
        build_streams(
            {"mmwave": {"type": "dca1000", "cfg": "???"}}, {"mmwave": SENSORS.build("mmwave")}, None
        )


def test_a_radar_cfg_that_does_not_match_the_plugin_names_the_field(tmp_path):
    from tests.drivers.test_dca1000 import CFG

    cfg = tmp_path / "profile.cfg"
    cfg.write_text(CFG)
    plugins = {"mmwave": SENSORS.build("mmwave")}  # the synthetic rig: 16 chirps of 64 samples
    with pytest.raises(
        ValueError, match=r"drivers.mmwave.cfg: .*n_samples 16 in the .cfg vs 64 in the plugin"
    ):
        build_streams({"mmwave": {"type": "dca1000", "cfg": str(cfg)}}, plugins, robot=None)
    matched = {"mmwave": SENSORS.build("mmwave", chirp_cfg=str(cfg))}
    streams = build_streams({"mmwave": {"type": "dca1000", "cfg": str(cfg)}}, matched, robot=None)
    assert streams["mmwave"].source.profile.n_samples == matched["mmwave"].n_samples


def test_a_stream_without_an_age_limit_is_named():
    from types import SimpleNamespace

    from omnivla.hardware.arm import SensorArm

    robot = SimpleNamespace(
        action_features={"gripper.pos": float}, observation_features={"gripper.pos": float}
    )
    streams = {"thermal": FrameStream("thermal", ScriptedSource([]))}
    plugins = {"thermal": SENSORS.build("thermal")}
    with pytest.raises(ValueError, match=r"max_age_s: no age limit for stream\(s\) \['thermal'\]"):
        SensorArm(robot, streams, plugins, max_age_s={"mmwave": 0.3})
    assert SensorArm(robot, streams, plugins, max_age_s=0.2).max_age_s == {"thermal": 0.2}

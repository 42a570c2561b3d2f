"""The microphone-array driver against a fake sounddevice stream fed a multichannel signal in blocks: the
window ending at the latest sample is the signal's, on the mapped channels, and gives the same sensor map."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from omnivla.drivers.mic_array import (
    RESPEAKER_6MIC,
    RESPEAKER_USB_4MIC,
    MicArray,
    MicArrayError,
    check_against,
)
from omnivla.registry import SENSORS
from omnivla.sensors.rig import build_rig
from omnivla.sim.tabletop import TabletopSim


class FakeStream:
    """Stands in for sounddevice.InputStream: keeps its arguments; ``feed`` calls the callback per block."""

    def __init__(self, **kwargs) -> None:
        self.kwargs, self.started = kwargs, False

    def start(self):
        self.started = True

    def stop(self):
        self.started = False

    def close(self):
        pass

    def feed(self, signal: np.ndarray, block: int, overflow_at: int | None = None) -> None:
        for i, start in enumerate(range(0, len(signal), block)):
            chunk = signal[start : start + block]
            status = SimpleNamespace(input_overflow=i == overflow_at)
            self.kwargs["callback"](chunk, len(chunk), None, status)


def _array(layout, **kwargs) -> tuple[MicArray, FakeStream]:
    made = {}

    def stream(**kw):
        made["stream"] = FakeStream(**kw)
        return made["stream"]

    array = MicArray(layout, stream=stream, **kwargs)
    array.start()
    return array, made["stream"]


def test_the_window_is_the_forward_models_signal_on_the_mapped_channels():
    acoustic = SENSORS.build("acoustic", geometry="respeaker6")
    sensors = {n: build_rig(n, {"plugin": n}) for n in ("thermal", "mmwave")} | {"acoustic": acoustic}
    live = TabletopSim(sensors).start("acoustic", seed=2)
    live.command(live.state)
    signal = acoustic.simulate(live.scene)  # (n_samples, 6)
    rng = np.random.default_rng(0)
    stream8 = rng.normal(size=(2 * 16000 - 500 + len(signal), 8)).astype(np.float32)  # the window wraps
    stream8[-len(signal) :, :6] = signal
    array, stream = _array(RESPEAKER_6MIC, sample_rate=16000, n_samples=len(signal))
    assert stream.started and stream.kwargs["channels"] == 8 and stream.kwargs["samplerate"] == 16000
    stream.feed(stream8, block=333, overflow_at=5)  # blocks straddle the ring's end
    window = array.window()
    np.testing.assert_array_equal(window, signal)
    np.testing.assert_array_equal(acoustic.preprocess(window).values, acoustic.preprocess(signal).values)
    assert array.overflows == 1
    check_against(array, n_mics=6, sample_rate=acoustic.sample_rate, n_samples=len(signal))


def test_the_usb_array_maps_its_raw_microphones():
    array, stream = _array(RESPEAKER_USB_4MIC, n_samples=4)
    block = np.arange(6 * 6, dtype=np.float32).reshape(6, 6)
    stream.feed(block, block=6)
    np.testing.assert_array_equal(array.window(), block[2:, 1:5])  # channels 1-4, the last 4 samples


def test_too_few_samples_wrong_channels_and_a_mismatched_plugin_are_named():
    array, stream = _array(RESPEAKER_6MIC, n_samples=1024)
    stream.feed(np.zeros((100, 8), np.float32), block=100)
    with pytest.raises(MicArrayError, match="100 samples so far; a window needs 1024"):
        array.window()
    with pytest.raises(MicArrayError, match="expected 8 channels"):
        stream.feed(np.zeros((10, 4), np.float32), block=10)
    with pytest.raises(MicArrayError, match="sample rate 16000 vs 48000"):
        check_against(array, n_mics=6, sample_rate=48000, n_samples=1024)
    with pytest.raises(MicArrayError, match="layout: unknown 'respeaker_9mic'"):
        MicArray("respeaker_9mic")

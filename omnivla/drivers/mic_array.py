"""Microphone arrays through sounddevice (PortAudio): a callback fills a ring buffer, and ``window()`` returns
the samples of the configured microphones for the window ending at the latest sample, as the ``acoustic``
plugin reads them ((n_samples, n_mics) float32). Input overflows reported by PortAudio are counted.

Channel maps of the arrays the paper's users have (the vendor's documentation):
* ReSpeaker 6-Mic Circular Array (Raspberry Pi HAT, ``seeed-8mic-voicecard``): 8 ALSA channels, the six
  microphones on channels 0-5, 6-7 the playback loopback;
* ReSpeaker USB Mic Array v2.0 with the 6-channel firmware: channel 0 the processed beam, channels 1-4 the
  four raw microphones, channel 5 the playback.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArrayLayout:
    channels: int  # what the device streams
    mic_channels: tuple[int, ...]  # which of them are the microphones, in the plugin's microphone order


RESPEAKER_6MIC = ArrayLayout(channels=8, mic_channels=(0, 1, 2, 3, 4, 5))
RESPEAKER_USB_4MIC = ArrayLayout(channels=6, mic_channels=(1, 2, 3, 4))
LAYOUTS = {"respeaker_6mic": RESPEAKER_6MIC, "respeaker_usb_4mic": RESPEAKER_USB_4MIC}


class MicArrayError(RuntimeError):
    """The device is absent, streams another channel count or rate, or has not filled a window yet."""


def _sounddevice_stream(**kwargs):
    try:
        import sounddevice
    except ImportError as exc:
        raise MicArrayError("the microphone array needs sounddevice: pip install sounddevice") from exc
    try:
        return sounddevice.InputStream(**kwargs)
    except Exception as exc:  # PortAudio: no such device, channel count or rate not supported
        raise MicArrayError(f"cannot open the microphone array {kwargs.get('device')!r}: {exc}") from exc


class MicArray:
    """``start()`` opens the stream; ``window()`` is the latest ``n_samples`` of the microphones."""

    def __init__(
        self,
        layout: ArrayLayout | str = RESPEAKER_6MIC,
        sample_rate: int = 16000,
        n_samples: int = 1024,
        device: int | str | None = None,
        buffer_s: float = 2.0,
        stream: Callable[..., object] = _sounddevice_stream,
    ) -> None:
        if isinstance(layout, str):
            if layout not in LAYOUTS:
                raise MicArrayError(f"layout: unknown '{layout}'; choose from {', '.join(LAYOUTS)}")
            layout = LAYOUTS[layout]
        if any(not 0 <= c < layout.channels for c in layout.mic_channels):
            raise MicArrayError(
                f"mic_channels {layout.mic_channels} outside the device's {layout.channels} channels"
            )
        self.layout, self.sample_rate, self.n_samples, self.device = (
            layout,
            int(sample_rate),
            int(n_samples),
            device,
        )
        size = max(int(buffer_s * sample_rate), 2 * self.n_samples)
        self._ring = np.zeros((size, len(layout.mic_channels)), dtype=np.float32)
        self._written = 0  # samples received since start
        self._lock = threading.Lock()
        self.overflows = 0
        self.last_block_at: float | None = None  # time.monotonic() of the latest block
        self._make_stream = stream
        self._stream = None

    def start(self) -> None:
        self._stream = self._make_stream(
            device=self.device,
            channels=self.layout.channels,
            samplerate=self.sample_rate,
            dtype="float32",
            callback=self._callback,
        )
        self._stream.start()

    def _callback(self, indata, frames, time_info, status) -> None:
        if status and getattr(status, "input_overflow", False):
            self.overflows += 1
        block = np.asarray(indata, dtype=np.float32)
        if block.ndim != 2 or block.shape[1] != self.layout.channels:
            raise MicArrayError(
                f"the device streams {block.shape} blocks, expected {self.layout.channels} channels"
            )
        mics = block[:, self.layout.mic_channels]
        with self._lock:
            size = len(self._ring)
            for start in range(0, len(mics), size):  # a block longer than the ring keeps its tail
                part = mics[start : start + size]
                at = self._written % size
                first = min(len(part), size - at)
                self._ring[at : at + first] = part[:first]
                self._ring[: len(part) - first] = part[first:]
                self._written += len(part)
            self.last_block_at = time.monotonic()

    def window(self) -> np.ndarray:
        """The latest ``n_samples`` samples of the microphones, oldest first: (n_samples, n_mics) float32."""
        with self._lock:
            if self._written < self.n_samples:
                raise MicArrayError(
                    f"{self._written} samples so far; a window needs {self.n_samples} "
                    f"({self.n_samples / self.sample_rate * 1000:.0f} ms after start)"
                )
            size = len(self._ring)
            end = self._written % size
            index = (np.arange(end - self.n_samples, end)) % size
            return self._ring[index].copy()

    def stop(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def check_against(array: MicArray, n_mics: int, sample_rate: int, n_samples: int) -> None:
    """The array streams what the ``acoustic`` plugin (of this checkpoint or board) reads; else an error
    naming both."""
    have = (len(array.layout.mic_channels), array.sample_rate, array.n_samples)
    want = (n_mics, sample_rate, n_samples)
    if have != want:
        names = ("microphones", "sample rate", "window")
        diff = ", ".join(f"{n} {h} vs {w}" for n, h, w in zip(names, have, want, strict=True) if h != w)
        raise MicArrayError(f"the array and the acoustic plugin differ: {diff} (array vs plugin)")

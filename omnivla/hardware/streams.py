"""Sensor streams read beside the control loop, and the rule that aligns them to a control tick.

Each sensor runs at its own rate (a Lepton at 8.7 Hz, a radar at its frame rate, a microphone array at 16 kHz)
and the arm at the control rate. A :class:`FrameStream` reads its driver in a thread of its own and keeps the
latest *complete* frame with the host time it arrived (``time.monotonic()``: wall-clock jumps never change an
age); a frame the driver flags as incomplete (a radar frame with a lost packet) is counted and never used.
A :class:`WindowStream` gives the audio window ending at the latest sample.

The alignment rule (:func:`align`): at a tick, every stream contributes its latest complete frame (audio: the
window ending at the tick); its age is the tick time minus the frame's arrival time, and a stream older than
its ``max_age_s`` is flagged stale. A stream whose driver failed (unplugged, timed out) raises
:class:`SensorStreamError` naming the sensor and the driver at the next tick.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class SensorStreamError(RuntimeError):
    """A sensor's driver failed or has not delivered a frame in time; the message names the sensor."""


@dataclass(frozen=True)
class Sample:
    native: np.ndarray  # the frame as the sensor plugin reads it (its ``raw_spec`` native format)
    stamp: float  # time.monotonic() when it arrived
    complete: bool = True  # False: the driver flagged it (lost packets); never used


class FrameSource(Protocol):
    """A driver reduced to what a stream needs: ``read()`` blocks until the next frame."""

    description: str  # names the device in errors, e.g. "lepton /dev/video0"

    def start(self) -> None: ...

    def read(self) -> Sample: ...

    def stop(self) -> None: ...


class FrameStream:
    """The latest complete frame of a frame-based sensor, read in a background thread."""

    def __init__(self, name: str, source: FrameSource) -> None:
        self.name, self.source = name, source
        self.incomplete = 0  # frames the driver flagged, dropped
        self.frames = 0
        self._latest: Sample | None = None
        self._error: BaseException | None = None
        self._lock = threading.Lock()
        self._fresh = threading.Condition(self._lock)
        self._running = False
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self.source.start()
        self._running = True
        self._thread = threading.Thread(target=self._read_forever, name=f"stream-{self.name}", daemon=True)
        self._thread.start()

    def _read_forever(self) -> None:
        while self._running:
            try:
                sample = self.source.read()
            except BaseException as exc:  # reported on the control thread, at the next tick
                with self._fresh:
                    self._error = exc
                    self._fresh.notify_all()
                return
            with self._fresh:
                if sample.complete:
                    self._latest, self.frames = sample, self.frames + 1
                    self._fresh.notify_all()
                else:
                    self.incomplete += 1

    def wait_first(self, timeout_s: float) -> None:
        """Block until the first complete frame (or raise naming the sensor)."""
        with self._fresh:
            self._fresh.wait_for(lambda: self._latest is not None or self._error is not None, timeout_s)
        self.latest()

    def latest(self) -> Sample:
        with self._lock:
            error, latest = self._error, self._latest
        if error is not None:
            raise SensorStreamError(
                f"sensor '{self.name}' ({self.source.description}) failed: {error}"
            ) from error
        if latest is None:
            raise SensorStreamError(
                f"sensor '{self.name}' ({self.source.description}) has not delivered a complete frame yet"
            )
        return latest

    def stop(self) -> None:
        self._running = False
        try:
            self.source.stop()
        finally:
            if self._thread is not None:
                self._thread.join(timeout=2.0)


class WindowSource(Protocol):
    """An audio driver: ``window()`` is the latest window, ``last_block_at`` when its last block arrived."""

    description: str
    last_block_at: float | None

    def start(self) -> None: ...

    def window(self) -> np.ndarray: ...

    def stop(self) -> None: ...


class WindowStream:
    """The audio window ending at the latest sample (the driver keeps the ring buffer)."""

    def __init__(self, name: str, source: WindowSource) -> None:
        self.name, self.source = name, source
        self.incomplete = 0

    def start(self) -> None:
        self.source.start()

    def wait_first(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.latest()
                return
            except SensorStreamError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.01)

    def latest(self) -> Sample:
        try:
            window = self.source.window()
        except Exception as exc:
            raise SensorStreamError(f"sensor '{self.name}' ({self.source.description}): {exc}") from exc
        stamp = self.source.last_block_at
        if stamp is None:
            raise SensorStreamError(f"sensor '{self.name}' ({self.source.description}) has no samples yet")
        return Sample(window, stamp)

    def stop(self) -> None:
        self.source.stop()


Stream = FrameStream | WindowStream


@dataclass(frozen=True)
class Aligned:
    """Every stream at one tick: the frames, when each arrived, how old it is, and which are stale."""

    tick: float
    natives: dict[str, np.ndarray]
    stamps: dict[str, float]
    ages: dict[str, float]
    stale: dict[str, bool]


def align(
    streams: Mapping[str, Stream],
    max_age_s: Mapping[str, float],
    now: Callable[[], float] = time.monotonic,
) -> Aligned:
    """The documented rule: each stream's latest complete frame (audio: the window ending now), its age at
    the tick, stale when older than its ``max_age_s``."""
    tick = now()
    natives, stamps, ages, stale = {}, {}, {}, {}
    for name, stream in streams.items():
        sample = stream.latest()
        natives[name], stamps[name] = sample.native, sample.stamp
        ages[name] = max(0.0, tick - sample.stamp)
        stale[name] = ages[name] > max_age_s[name]
    return Aligned(tick, natives, stamps, ages, stale)

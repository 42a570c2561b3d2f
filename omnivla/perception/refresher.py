"""Object phrases refreshed in the background: a slow VLM never stalls the control loop.

:class:`PhraseRefresher` calls a prompter at task start and then every ``period_s`` seconds in a daemon
thread. :meth:`~PhraseRefresher.current` never blocks: it returns the last good phrases (the ``initial`` ones
until the first reply). A failing call keeps the last good phrases; a hanging call is abandoned at the next
task start or at :meth:`~PhraseRefresher.stop` (its late reply is discarded).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable, Mapping

import numpy as np

from omnivla.perception.segmenter import Prompter

log = logging.getLogger(__name__)


class PhraseRefresher:
    def __init__(
        self,
        prompter: Prompter,
        sensors: Iterable[str] = (),
        period_s: float = 10.0,
        initial: Mapping[str, list[str]] | None = None,
        default: list[str] | None = None,
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"prompter.period_s must be > 0, got {period_s}")
        self.prompter = prompter
        self.period_s = float(period_s)
        self.default = list(default or ["object"])
        self._sensors = list(dict.fromkeys(sensors))
        self._initial = {k: list(v) for k, v in (initial or {}).items()}
        self._phrases = {k: list(v) for k, v in self._initial.items()}
        self._lock = threading.Lock()
        self._generation = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._task = ""
        self._rgb: np.ndarray | None = None
        self.refreshes = 0
        self.failures = 0
        self.last_error: BaseException | None = None

    # ---- caller side (never blocks) ---------------------------------------------------------------
    def current(self, sensor: str) -> list[str]:
        with self._lock:
            if sensor not in self._sensors:  # first asked now: refresh it without waiting a period
                self._sensors.append(sensor)
                self._wake.set()
            return list(self._phrases.get(sensor, self.default))

    def update_frame(self, rgb: np.ndarray | None) -> None:
        with self._lock:
            self._rgb = rgb

    @property
    def task(self) -> str:
        return self._task

    def start(self, task: str, rgb: np.ndarray | None = None) -> None:
        """A new task: refresh now (in the background) and then every ``period_s``; any older worker,
        even one stuck in a hanging call, is abandoned."""
        with self._lock:
            self._generation += 1
            generation = self._generation
            self._task, self._rgb = task, rgb
            self._phrases = {k: list(v) for k, v in self._initial.items()}  # never the last task's phrases
        self._stop.clear()
        self._wake.set()  # an idle older worker wakes up, sees the new generation and exits
        self._wake = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(generation, self._wake), name="omnivla-phrase-refresher", daemon=True
        )
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> bool:
        """Stop refreshing; True when the worker ended within ``timeout`` (False: it hangs in a call and
        is left as a daemon thread whose reply will be discarded)."""
        with self._lock:
            self._generation += 1
        self._stop.set()
        self._wake.set()
        thread, self._thread = self._thread, None
        if thread is None:
            return True
        thread.join(timeout)
        if thread.is_alive():
            log.warning("phrase refresher: the prompter did not return within %.1fs; abandoning it", timeout)
            return False
        return True

    def __enter__(self) -> PhraseRefresher:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ---- worker ------------------------------------------------------------------------------------
    def _live(self, generation: int) -> bool:
        return generation == self._generation and not self._stop.is_set()

    def _run(self, generation: int, wake: threading.Event) -> None:
        while self._live(generation):
            self._refresh(generation)
            wake.wait(self.period_s)
            wake.clear()

    def _refresh(self, generation: int) -> None:
        with self._lock:
            task, rgb, sensors = self._task, self._rgb, list(self._sensors)
        fresh = {}
        for sensor in sensors:
            try:
                phrases = self.prompter.phrases(task, rgb, sensor)
                if not phrases or not all(isinstance(p, str) and p.strip() for p in phrases):
                    raise ValueError(f"prompter returned no usable phrases: {phrases!r}")
                fresh[sensor] = list(phrases)
            except Exception as exc:  # keep the last good phrases; the loop goes on
                self.failures += 1
                self.last_error = exc
                log.warning(
                    "phrase refresher: prompter failed for '%s' (%s); keeping the last phrases", sensor, exc
                )
        with self._lock:
            if generation != self._generation:
                return  # a late reply of an abandoned task
            self._phrases.update(fresh)
            self.refreshes += 1

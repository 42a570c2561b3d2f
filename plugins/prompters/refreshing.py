"""``refreshing`` prompter: wraps another prompter (e.g. ``openai``) in a :class:`PhraseRefresher`, for live
inference. ``phrases`` never blocks: a new task text starts a background refresh; until the first reply the
``initial`` phrases are used."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from omnivla.perception.refresher import PhraseRefresher
from omnivla.perception.segmenter import Prompter
from omnivla.registry import PROMPTERS, build_plugin


@PROMPTERS.register("refreshing")
class RefreshingPrompter(Prompter):
    def __init__(
        self,
        inner: Mapping[str, Any] | Prompter,
        period_s: float = 10.0,
        initial: Mapping[str, list[str]] | None = None,
        default: list[str] | None = None,
    ) -> None:
        self.inner = (
            inner if isinstance(inner, Prompter) else build_plugin(PROMPTERS, inner, "prompter.inner")
        )
        self.refresher = PhraseRefresher(self.inner, period_s=period_s, initial=initial, default=default)

    def phrases(self, task, rgb, sensor) -> list[str]:
        if self.refresher._thread is None or task != self.refresher.task:
            self.refresher.start(task, rgb)
        else:
            self.refresher.update_frame(rgb)
        return self.refresher.current(sensor)

    def close(self, timeout: float = 2.0) -> bool:
        return self.refresher.stop(timeout)

    def fingerprint(self) -> dict:
        return {
            "plugin": "refreshing",
            "inner": self.inner.fingerprint(),
            "period_s": self.refresher.period_s,
        }

    def __getstate__(self) -> dict:
        raise TypeError(
            "the refreshing prompter runs a thread: use it for live inference, not in data loaders"
        )

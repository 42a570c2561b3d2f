"""``static`` prompter: object phrases per sensor from the config (no VLM call)."""

from __future__ import annotations

from omnivla.perception.segmenter import Prompter
from omnivla.registry import PROMPTERS


@PROMPTERS.register("static")
class StaticPrompter(Prompter):
    def __init__(self, phrases: dict[str, list[str]] | None = None, default: list[str] | None = None) -> None:
        self._phrases = {k: list(v) for k, v in (phrases or {}).items()}
        self._default = list(default or ["object"])

    def phrases(self, task, rgb, sensor) -> list[str]:
        return self._phrases.get(sensor, self._default)

    def fingerprint(self) -> dict:
        return {"plugin": "static", "phrases": self._phrases, "default": self._default}

"""``openai`` prompter: GPT-4o names the task-relevant objects per sensor from the task text and RGB frame.

Uses the official ``openai`` client (``pip install 'omnivla[openai]'``), the key from ``OPENAI_API_KEY``.
Each call has a timeout and bounded retries with exponential backoff; a reply is validated
(:func:`omnivla.perception.vlm_reply.parse_phrases`) and rejected (logged, retried) when malformed, empty or
off-topic. After the last retry :class:`PrompterError` is raised; the background refresher then keeps the
last good phrases. One request answers every sensor of a frame (cached for the other sensors' calls).
"""

from __future__ import annotations

import base64
import logging
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import cv2
import numpy as np

from omnivla.perception.segmenter import Prompter
from omnivla.perception.vlm_reply import PromptReplyError, parse_phrases
from omnivla.registry import PROMPTERS

log = logging.getLogger(__name__)

SENSOR_HINTS = {
    "thermal": "objects whose temperature matters for the task (hot or cold), seen by a thermal camera",
    "mmwave": "objects a mmWave radar sees through occlusion (metal, hidden items, containers)",
    "acoustic": "objects that emit or are located by sound, seen by a microphone array",
}
SYSTEM = (
    "You name the physical objects a robot must attend to. Reply with JSON only: an object mapping each "
    'sensor name to a list of at most {n} short noun phrases (1-4 words, e.g. "drink can"), no prose.'
)


class PrompterError(RuntimeError):
    """The VLM gave no usable reply within the retries."""


@PROMPTERS.register("openai")
class OpenAIPrompter(Prompter):
    def __init__(
        self,
        sensors: Sequence[str] = ("thermal", "mmwave", "acoustic"),
        model: str = "gpt-4o",
        hints: Mapping[str, str] | None = None,
        timeout_s: float = 20.0,
        max_retries: int = 3,
        backoff_s: float = 1.0,
        max_phrases: int = 4,
        image_side: int = 512,
        jpeg_quality: int = 85,
        api_key_env: str = "OPENAI_API_KEY",
        client: Any = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.sensors = list(sensors)
        self.model = model
        self.hints = {**SENSOR_HINTS, **(hints or {})}
        self.timeout_s = float(timeout_s)
        self.max_retries = int(max_retries)
        self.backoff_s = float(backoff_s)
        self.max_phrases = int(max_phrases)
        self.image_side = int(image_side)
        self.jpeg_quality = int(jpeg_quality)
        self.api_key_env = api_key_env
        self._client = client
        self._sleep = sleep
        self._cache: tuple[Any, dict[str, list[str]]] | None = None

    def fingerprint(self) -> dict:
        keep = ("sensors", "model", "hints", "max_phrases", "image_side", "jpeg_quality")
        return {"plugin": "openai"} | {k: getattr(self, k) for k in keep}

    def client(self):
        if self._client is None:
            try:
                import openai
            except ImportError:
                raise ImportError(
                    "the openai prompter needs the openai client: pip install 'omnivla[openai]'"
                ) from None
            key = os.environ.get(self.api_key_env)
            if not key:
                raise PrompterError(f"the openai prompter needs an API key in ${self.api_key_env}")
            self._client = openai.OpenAI(api_key=key, timeout=self.timeout_s, max_retries=0)
        return self._client

    def phrases(self, task, rgb, sensor) -> list[str]:
        key = (task, None if rgb is None else (rgb.shape, hash(rgb[::8, ::8].tobytes())))
        if self._cache is None or self._cache[0] != key or sensor not in self._cache[1]:
            sensors = list(dict.fromkeys([*self.sensors, sensor]))
            self._cache = (key, self.ask(task, rgb, sensors))
        return list(self._cache[1][sensor])

    def messages(self, task: str, rgb: np.ndarray | None, sensors: Sequence[str]) -> list[dict]:
        lines = "\n".join(f"- {s}: {self.hints.get(s, 'objects this sensor can see')}" for s in sensors)
        content: list[dict] = [{"type": "text", "text": f"Task: {task}\nSensors:\n{lines}"}]
        if rgb is not None:
            content.append(
                {
                    "type": "image_url",
                    "image_url": {"url": jpeg_data_url(rgb, self.image_side, self.jpeg_quality)},
                }
            )
        return [
            {"role": "system", "content": SYSTEM.format(n=self.max_phrases)},
            {"role": "user", "content": content},
        ]

    def ask(self, task: str, rgb: np.ndarray | None, sensors: Sequence[str]) -> dict[str, list[str]]:
        """One validated reply, retrying failures and rejected replies with exponential backoff."""
        client, messages = self.client(), self.messages(task, rgb, sensors)
        errors = []
        for attempt in range(self.max_retries + 1):
            try:
                reply = client.chat.completions.create(
                    model=self.model,
                    messages=messages,
                    response_format={"type": "json_object"},
                    temperature=0,
                    timeout=self.timeout_s,
                )
                return parse_phrases(reply.choices[0].message.content or "", sensors, self.max_phrases)
            except PromptReplyError as exc:
                log.warning("openai prompter: rejected reply (attempt %d): %s", attempt + 1, exc)
                errors.append(str(exc))
            except Exception as exc:  # network, timeout, rate limit, server error
                log.warning(
                    "openai prompter: call failed (attempt %d): %s: %s", attempt + 1, type(exc).__name__, exc
                )
                errors.append(f"{type(exc).__name__}: {exc}")
            if attempt < self.max_retries:
                self._sleep(self.backoff_s * 2**attempt)
        raise PrompterError(
            f"no usable reply from {self.model} after {self.max_retries + 1} tries: {errors[-1]}"
        )


def jpeg_data_url(rgb: np.ndarray, side: int = 512, quality: int = 85) -> str:
    """RGB uint8 -> ``data:image/jpeg;base64,...``, the longer side at most ``side`` pixels."""
    h, w = rgb.shape[:2]
    scale = min(1.0, side / max(h, w))
    if scale < 1.0:
        rgb = cv2.resize(rgb, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("could not encode the RGB frame as JPEG")
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode()

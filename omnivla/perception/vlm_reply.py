"""Validation of a VLM's object-phrase reply: malformed, empty or off-topic replies are rejected."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence

_PHRASE = re.compile(r"^[a-z0-9][a-z0-9 \-']*$")
#: replies that name no object
NON_OBJECTS = frozenset(
    {
        "none",
        "nothing",
        "n/a",
        "na",
        "null",
        "unknown",
        "no object",
        "no objects",
        "object",
        "objects",
        "thing",
        "things",
        "item",
        "items",
        "sorry",
        "i don't know",
        "not sure",
        "cannot tell",
        "anything",
    }
)


class PromptReplyError(ValueError):
    """The VLM's reply cannot be used (malformed JSON, wrong shape, empty, or naming no object)."""


def parse_phrases(
    text: str, sensors: Sequence[str], max_phrases: int = 4, max_words: int = 4
) -> dict[str, list[str]]:
    """``{"thermal": ["drink can"], ...}`` (or a bare list for one sensor) -> clean phrases per sensor.

    Each phrase: lower case, 1..``max_words`` words of letters, digits, hyphens; generic non-objects
    ("none", "object", ...) are dropped. A sensor left with no phrase rejects the whole reply.
    """
    body = text.strip()
    fence = re.match(r"^```(?:json)?\s*(.*?)\s*```$", body, flags=re.S)
    if fence:
        body = fence.group(1)
    try:
        data = json.loads(body)
    except json.JSONDecodeError as exc:
        raise PromptReplyError(f"reply is not JSON ({exc.msg}): {text[:120]!r}") from None
    if isinstance(data, list) and len(sensors) == 1:
        data = {sensors[0]: data}
    if not isinstance(data, dict):
        raise PromptReplyError(
            f"reply must be a JSON object {{sensor: [phrases]}}, got {type(data).__name__}"
        )
    out = {}
    for sensor in sensors:
        if sensor not in data:
            raise PromptReplyError(f"reply has no phrases for sensor '{sensor}' (keys: {sorted(data)})")
        items = data[sensor]
        if not isinstance(items, list):
            raise PromptReplyError(f"phrases for '{sensor}' must be a list, got {type(items).__name__}")
        clean = []
        for item in items:
            if not isinstance(item, str):
                continue
            p = " ".join(item.strip().lower().rstrip(".").split())
            if (
                p
                and p not in NON_OBJECTS
                and _PHRASE.match(p)
                and len(p.split()) <= max_words
                and p not in clean
            ):
                clean.append(p)
        if not clean:
            raise PromptReplyError(f"reply names no object for sensor '{sensor}': {items!r}")
        out[sensor] = clean[:max_phrases]
    return out

"""``periodic``: the inner segmenter runs every N frames per sensor; masks are held in between."""

from __future__ import annotations

import numpy as np
import pytest

from omnivla.perception.segmenter import SENSOR_NAME_KEY, Segmenter
from omnivla.registry import SEGMENTERS

HW = (8, 10)


class Counting(Segmenter):
    registry_name = "counting"

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[str, ...]]] = []
        self.resets = 0

    def segment(self, rgb, phrases, observation=None):
        self.calls.append((observation[SENSOR_NAME_KEY], tuple(phrases)))
        mask = np.zeros(rgb.shape[:2], bool)
        mask.flat[len(self.calls)] = True  # a different mask per call
        return mask

    def reset(self) -> None:
        self.resets += 1


def obs(sensor: str) -> dict:
    return {SENSOR_NAME_KEY: sensor}


def test_segments_every_period_and_holds_the_mask_in_between() -> None:
    inner = Counting()
    seg = SEGMENTERS.build("periodic", inner=inner, period=3)
    rgb = np.zeros((*HW, 3), np.uint8)
    masks = [seg.segment(rgb, ["can"], obs("thermal")) for _ in range(7)]
    assert len(inner.calls) == 3  # frames 0, 3, 6
    assert all(np.array_equal(masks[0], m) for m in masks[1:3])
    assert not np.array_equal(masks[2], masks[3]) and np.array_equal(masks[3], masks[5])


def test_new_phrases_sensors_and_reset_segment_at_once() -> None:
    inner = Counting()
    seg = SEGMENTERS.build("periodic", inner=inner, period=5)
    rgb = np.zeros((*HW, 3), np.uint8)
    seg.segment(rgb, ["can"], obs("thermal"))
    seg.segment(rgb, ["box"], obs("mmwave"))  # another sensor: its own schedule
    seg.segment(rgb, ["can"], obs("thermal"))  # held
    seg.segment(rgb, ["bottle"], obs("thermal"))  # phrases changed
    seg.segment(np.zeros((4, 4, 3), np.uint8), ["bottle"], obs("thermal"))  # frame size changed
    assert inner.calls == [
        ("thermal", ("can",)),
        ("mmwave", ("box",)),
        ("thermal", ("bottle",)),
        ("thermal", ("bottle",)),
    ]
    seg.reset()
    seg.segment(np.zeros((4, 4, 3), np.uint8), ["bottle"], obs("thermal"))
    assert len(inner.calls) == 5 and inner.resets == 1


def test_period_one_is_every_frame_and_bad_period_is_named() -> None:
    inner = Counting()
    seg = SEGMENTERS.build("periodic", inner=inner, period=1)
    for _ in range(4):
        seg.segment(np.zeros((*HW, 3), np.uint8), ["can"], obs("thermal"))
    assert len(inner.calls) == 4
    with pytest.raises(ValueError, match="segmenter.period must be >= 1"):
        SEGMENTERS.build("periodic", inner=inner, period=0)
    built = SEGMENTERS.build("periodic", inner={"plugin": "full"}, period=2)
    assert built.fingerprint() == {"plugin": "periodic", "inner": built.inner.fingerprint(), "period": 2}

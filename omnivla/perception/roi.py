"""Eq. 3 where the mask is: calibrate and colour each sensor only inside its mask's bounding box.

With alpha = 1 the sensor-masked image is the sensor image inside the mask and RGB outside, and with any
alpha the pixels outside the mask are RGB. A sensor whose calibration and colormap work per pixel then needs
its image only in the mask's bounding box (for a tabletop object, a sixth of a 480 x 640 frame or less).
Regions are exact: bit for bit the full frame's pixels ``[box]`` (tests/perception/test_compose_roi.py), so
the policy sees the same pixels whichever path made them. The full calibrated map and sensor image are still
computed on first use (previews, precompute's ``raw`` images, the ``sensor`` segmenter).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from omnivla.perception.representation import check_frame_mask, check_rgb, mask_box, masked_image
from omnivla.sensors.base import SensorMap, SensorPlugin
from omnivla.sensors.calibration import Box, box_is_full


class SensorFrame:
    """One sensor in one frame: its SensorMap; the full calibrated map and image, computed on first use; and
    :meth:`region`, the image inside a box, computed alone where the sensor allows it."""

    def __init__(self, sensor: SensorPlugin, sensor_map: SensorMap, image_hw: tuple[int, int]) -> None:
        self.sensor = sensor
        self.map = sensor_map
        self.hw = (int(image_hw[0]), int(image_hw[1]))
        self._aligned: np.ndarray | None = None
        self._image: np.ndarray | None = None

    @property
    def aligned(self) -> np.ndarray:
        """float32 (H, W) calibrated map, NaN outside the sensor's field of view."""
        if self._aligned is None:
            self._aligned = self.sensor.calibrate(self.map, self.hw)
        return self._aligned

    @property
    def image(self) -> np.ndarray:
        """uint8 (H, W, 3) sensor image (the colormapped calibrated map)."""
        if self._image is None:
            self._image = self.sensor.colormap(self.aligned)
        return self._image

    def region(self, box: Box) -> np.ndarray:
        """``image[box]``, computing only the box unless the full image is already there or must be made."""
        rows, cols = box
        if self._image is not None or box_is_full(box, self.hw):
            return self.image[box]
        out = None
        if self._aligned is not None:  # already calibrated in full (a segmenter asked): only colour the box
            colour_region = getattr(self.sensor, "colour_region", None)
            out = colour_region(self._aligned, box) if callable(colour_region) else None
        elif callable(getattr(self.sensor, "image_region", None)):
            # the sensor can compute a region alone (``image_region(map, hw, box)``, None where that is not
            # exact; :class:`omnivla.sensors.calibrated.CalibratedSensor` has it)
            out = self.sensor.image_region(self.map, self.hw, box)
        if out is None:  # the sensor cannot make a region alone: cut it from the full image
            return self.image[box]
        shape = (rows.stop - rows.start, cols.stop - cols.start, 3)
        if out.shape != shape or out.dtype != np.uint8:
            name = getattr(self.sensor, "registry_name", type(self.sensor).__name__)
            raise ValueError(
                f"sensor '{name}': region image must be uint8 {shape}, got {out.dtype} {out.shape}"
            )
        return out


class FrameMaps(Mapping[str, np.ndarray]):
    """Read-only ``{sensor: SensorFrame.<attr>}``: full maps or images computed when first looked up."""

    def __init__(self, frames: Mapping[str, SensorFrame], attr: str) -> None:
        self._frames, self._attr = frames, attr

    def __getitem__(self, name: str) -> np.ndarray:
        return getattr(self._frames[name], self._attr)

    def __iter__(self) -> Iterator[str]:
        return iter(self._frames)

    def __len__(self) -> int:
        return len(self._frames)

    def __repr__(self) -> str:
        return f"FrameMaps({self._attr}: {list(self._frames)})"


class LazyObservation(Mapping[str, Any]):
    """An observation plus one key whose value is computed when first looked up (the calibrated map for
    segmenters that threshold it; model segmenters never look, so it is never computed for them)."""

    def __init__(self, base: Mapping[str, Any], key: str, compute: Callable[[], Any]) -> None:
        self._base, self._key, self._compute = base, key, compute

    def __getitem__(self, key: str) -> Any:
        return self._compute() if key == self._key else self._base[key]

    def __iter__(self) -> Iterator[str]:
        yield from (k for k in self._base if k != self._key)
        yield self._key

    def __len__(self) -> int:
        return len(self._base) + (self._key not in self._base)

    def __contains__(self, key: object) -> bool:
        return key == self._key or key in self._base


def compose_masked(
    rgb: np.ndarray,
    frames: Mapping[str, SensorFrame],
    masks: Mapping[str, np.ndarray],
    alpha: float | Mapping[str, float] = 1.0,
) -> dict[str, np.ndarray]:
    """``compose("masked", rgb, {n: f.image}, masks, alpha)``, the same pixels, with each sensor's image
    computed only inside its mask's bounding box (nothing for an empty mask)."""
    check_rgb(rgb)
    boxes: dict[int, Box | None] = {}  # sensors often share one mask: one bounding box

    def box_of(mask: np.ndarray) -> Box | None:
        if id(mask) not in boxes:
            boxes[id(mask)] = mask_box(mask)
        return boxes[id(mask)]

    def check(name: str, frame: SensorFrame, mask: np.ndarray) -> None:
        check_frame_mask(name, rgb, mask)
        if frame.hw != rgb.shape[:2]:
            raise ValueError(
                f"sensor '{name}' was calibrated for {frame.hw}, the RGB frame is {rgb.shape[:2]}"
            )

    return {
        name: masked_image(
            name, rgb, masks, alpha, functools.partial(check, name, frame), frame.region, box_of
        )
        for name, frame in frames.items()
    }

"""The sensor contract: raw frame -> SensorMap -> aligned map in the RGB frame -> colour image.

Every sensor plugin subclasses :class:`SensorPlugin`. The pipeline is the same for training, precompute and
live inference, so a colour in a sensor image always means the same physical value.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

RAW_KEY_PREFIX = "observation.sensors."


@dataclass(frozen=True)
class SensorMap:
    """A sensor measurement as a 2-D map, before alignment to the RGB camera.

    ``values`` is float32 (rows, cols). Angular maps (radar, microphone array) carry ascending
    ``azimuth_deg`` (cols,) and ``elevation_deg`` (rows,); rows are elevation, columns azimuth.
    ``flags`` records documented fallbacks (e.g. ``"silent"`` for an all-zero frame, ``"nonfinite"`` when
    NaN/Inf samples were replaced) so callers can count them.
    """

    values: np.ndarray
    unit: str  # any physical unit: "dB", "degC", "m", ...
    kind: Literal["angular", "pixel"]
    azimuth_deg: np.ndarray | None = None
    elevation_deg: np.ndarray | None = None
    flags: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if self.values.ndim != 2:
            raise ValueError(f"SensorMap.values must be 2-D (rows, cols), got shape {self.values.shape}")
        if self.kind == "angular":
            rows, cols = self.values.shape
            if self.azimuth_deg is None or self.elevation_deg is None:
                raise ValueError("an angular SensorMap needs azimuth_deg and elevation_deg")
            if self.azimuth_deg.shape != (cols,) or self.elevation_deg.shape != (rows,):
                raise ValueError(
                    f"SensorMap axes do not match values {self.values.shape}: azimuth_deg "
                    f"{self.azimuth_deg.shape}, elevation_deg {self.elevation_deg.shape}"
                )


@dataclass(frozen=True)
class RawSpec:
    """How a sensor's raw frame is stored in a LeRobotDataset (always float32; complex as a trailing 2)."""

    shape: tuple[int, ...]
    dtype: str = "float32"

    def feature(self) -> dict:
        """The LeRobotDataset feature entry of the stream."""
        return {"dtype": self.dtype, "shape": tuple(self.shape), "names": None}


class SensorPlugin(ABC):
    """Base class of all sensors. Subclasses register with ``@SENSORS.register("name")``."""

    registry_name: ClassVar[str]
    #: unit of the maps this sensor produces (any physical unit: "dB", "degC", "m", ...)
    unit: ClassVar[str]
    #: what a simulator must render for this sensor (``omnivla.sensors.scene`` capabilities, e.g.
    #: TEMPERATURE_RENDER); a sensor whose ``simulate(scene)`` needs only the scene declares none
    renders: ClassVar[frozenset[str]] = frozenset()
    #: constructor arguments that change only how frames are read and shown, never ``simulate()`` or the
    #: stored raw frame: a simulated dataset's rig leaves them out (:mod:`omnivla.sensors.rig`)
    view_only: ClassVar[frozenset[str]] = frozenset(
        {"vmin", "vmax", "colormap", "nan_color", "calibration", "dynamic_range_db", "reference_db"}
    )

    @property
    def raw_key(self) -> str:
        """Dataset/observation key of this sensor's raw stream."""
        return RAW_KEY_PREFIX + self.registry_name

    @abstractmethod
    def raw_spec(self) -> RawSpec:
        """Shape and dtype of the stored raw frame."""

    def to_storage(self, raw: np.ndarray) -> np.ndarray:
        """Native raw frame -> float32 array of :meth:`raw_spec` shape (identity for real-valued sensors)."""
        return np.asarray(raw, dtype=np.float32)

    def from_storage(self, stored: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_storage`."""
        return np.asarray(stored, dtype=np.float32)

    def as_native(self, frame: np.ndarray) -> np.ndarray:
        """A frame as the driver delivers it, or as datasets store it (float32 of :meth:`raw_spec`'s shape,
        as lerobot's environment loop passes observations on) -> the native frame, converted as at recording
        (a stored frame is read back; a native one goes through :meth:`to_storage` first)."""
        array = np.asarray(frame)
        spec = self.raw_spec()
        if array.dtype == np.dtype(spec.dtype) and array.shape == tuple(spec.shape):
            return self.from_storage(array)
        return self.from_storage(self.to_storage(array))

    @abstractmethod
    def preprocess(self, raw: np.ndarray) -> SensorMap:
        """Native raw frame (the formats of docs/ARCHITECTURE.md, "Sensors") -> SensorMap. Never returns NaN
        from finite garbage."""

    @abstractmethod
    def calibrate(self, sensor_map: SensorMap, image_hw: tuple[int, int]) -> np.ndarray:
        """SensorMap -> float32 (H, W) in the RGB camera's pixel grid, NaN outside the sensor's FOV."""

    @abstractmethod
    def colormap(self, aligned: np.ndarray) -> np.ndarray:
        """Aligned map -> uint8 (H, W, 3) RGB with a fixed physical range."""

    def image(self, raw: np.ndarray, image_hw: tuple[int, int]) -> np.ndarray:
        """The whole chain: raw frame -> colour sensor image in the RGB frame."""
        return self.colormap(self.calibrate(self.preprocess(raw), image_hw))

    def simulate(self, scene: Any) -> np.ndarray:
        """Forward model for the simulator: scene -> native raw frame. Optional."""
        raise NotImplementedError(f"sensor '{self.registry_name}' has no forward model")

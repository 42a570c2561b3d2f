"""A lerobot robot and the sensor streams as one device: an observation per control tick in the keys datasets
and policies use, and actions as vectors in the robot's motor order.

* ``observation.state`` (the robot's joint features, in order), ``observation.images.<camera>`` (the robot's
  cameras as lerobot's drivers deliver them), ``observation.sensors.<name>`` (each stream aligned to the tick
  by :func:`omnivla.hardware.streams.align`);
* ``streams.<name>``: ``[timestamp_s, age_s, stale]`` of the frame used (timestamp from the episode's start;
  age at the tick; stale 1 when older than ``max_age_s``). lerobot's policies read only ``observation.*``
  and ``action``, so they never take these (or the raw streams, see ``omnivla.data.lerobot_view``) as state;
* ``observation.object_labels`` where the robot knows them (a simulated robot: the ``oracle`` segmenter's
  masks).
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from omnivla.hardware.sources import check_fits
from omnivla.hardware.streams import Aligned, Stream, align
from omnivla.perception.segmenter import OBJECT_LABELS_KEY

STREAM_PREFIX = "streams."
STREAM_FIELDS = ["timestamp_s", "age_s", "stale"]


def stream_key(name: str) -> str:
    return f"{STREAM_PREFIX}{name}"


@dataclass(frozen=True)
class Reading:
    """One tick: the robot's observation, the aligned sensor streams."""

    robot: dict[str, Any]
    sensors: Aligned


class SensorArm:
    """``robot`` (a lerobot ``Robot``) with ``streams`` for the sensors ``plugins`` read."""

    def __init__(
        self,
        robot,
        streams: Mapping[str, Stream],
        plugins: Mapping[str, Any],
        max_age_s: float | Mapping[str, float] = 0.5,
        first_frame_timeout_s: float = 5.0,
    ) -> None:
        unknown = set(streams) ^ set(plugins)
        if unknown:
            raise ValueError(f"streams and sensor plugins differ: {sorted(unknown)}")
        self.robot, self.streams, self.plugins = robot, dict(streams), dict(plugins)
        if isinstance(max_age_s, Mapping):
            missing = [n for n in self.streams if n not in max_age_s]
            if missing:
                raise ValueError(f"max_age_s: no age limit for stream(s) {missing}")
            self.max_age_s = {n: float(max_age_s[n]) for n in self.streams}
        else:
            self.max_age_s = dict.fromkeys(self.streams, float(max_age_s))
        self.first_frame_timeout_s = first_frame_timeout_s
        self.motors = [k for k, v in robot.action_features.items() if v is float]
        self.state_names = [k for k, v in robot.observation_features.items() if v is float]
        self.cameras = [k for k, v in robot.observation_features.items() if isinstance(v, tuple)]
        self.labels = bool(getattr(robot, "provides_object_labels", False))

    # ------------------------------------------------------------------------------------------ lifecycle
    def connect(self) -> None:
        """The robot, then every stream, each checked on its first frame against its plugin."""
        self.robot.connect()
        try:
            for stream in self.streams.values():
                stream.start()
            for name, stream in self.streams.items():
                stream.wait_first(self.first_frame_timeout_s)
                check_fits(name, stream, self.plugins[name])
        except BaseException:
            self.disconnect()
            raise

    def disconnect(self) -> None:
        for stream in self.streams.values():
            with contextlib.suppress(Exception):  # a stream that failed; the robot must still be released
                stream.stop()
        if self.robot.is_connected:
            self.robot.disconnect()

    # --------------------------------------------------------------------------------------- observation
    def features(self, use_video: bool = False) -> dict[str, dict]:
        """The LeRobotDataset features of a recording."""
        from lerobot.utils.feature_utils import hw_to_dataset_features

        features = hw_to_dataset_features(self.robot.observation_features, "observation", use_video)
        features |= hw_to_dataset_features(self.robot.action_features, "action", use_video)
        for name, plugin in self.plugins.items():
            features[plugin.raw_key] = plugin.raw_spec().feature()
            features[stream_key(name)] = {"dtype": "float32", "shape": (3,), "names": list(STREAM_FIELDS)}
        if self.labels:
            h, w = next(v for v in self.robot.observation_features.values() if isinstance(v, tuple))[:2]
            features[OBJECT_LABELS_KEY] = {"dtype": "uint8", "shape": (h, w), "names": ["height", "width"]}
        return features

    def read(self) -> Reading:
        observation = self.robot.get_observation()
        return Reading(dict(observation), align(self.streams, self.max_age_s))

    def state(self, reading: Reading) -> np.ndarray:
        return np.asarray([reading.robot[n] for n in self.state_names], dtype=np.float32)

    def frame(self, reading: Reading, action: Mapping[str, float], episode_start: float) -> dict[str, Any]:
        """The dataset frame of a tick (raw streams in the plugins' storage format)."""
        frame: dict[str, Any] = {
            "observation.state": self.state(reading),
            "action": np.asarray([action[m] for m in self.motors], dtype=np.float32),
        }
        for camera in self.cameras:
            frame[f"observation.images.{camera}"] = reading.robot[camera]
        if self.labels:
            frame[OBJECT_LABELS_KEY] = reading.robot["object_labels"]
        aligned = reading.sensors
        for name, plugin in self.plugins.items():
            frame[plugin.raw_key] = plugin.to_storage(aligned.natives[name])
            frame[stream_key(name)] = np.asarray(
                [aligned.stamps[name] - episode_start, aligned.ages[name], float(aligned.stale[name])],
                dtype=np.float32,
            )
        return frame

    def action_dict(self, action: np.ndarray) -> dict[str, float]:
        if len(action) != len(self.motors):
            raise ValueError(f"action has {len(action)} values; the robot's motors are {self.motors}")
        return {m: float(v) for m, v in zip(self.motors, action, strict=True)}

    # -------------------------------------------- the control loop's Robot (omnivla.deploy.ControlLoop)
    def get_observation(self) -> dict[str, Any]:
        """Native frames in the policy's keys, with ``timestamps`` the loop checks for staleness."""
        reading = self.read()
        observation: dict[str, Any] = {"observation.state": self.state(reading)}
        for camera in self.cameras:
            observation[f"observation.images.{camera}"] = reading.robot[camera]
        if self.labels:
            observation[OBJECT_LABELS_KEY] = reading.robot["object_labels"]
        stamps = {}
        for name, plugin in self.plugins.items():
            observation[plugin.raw_key] = reading.sensors.natives[name]
            stamps[plugin.raw_key] = reading.sensors.stamps[name]
        observation["timestamps"] = stamps
        return observation

    def send_action(self, action: np.ndarray) -> None:
        self.robot.send_action(self.action_dict(np.asarray(action)))

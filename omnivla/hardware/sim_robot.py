"""The MuJoCo SO-101 benchmark behind lerobot's ``Robot`` interface, its scripted expert behind lerobot's
``Teleoperator`` interface, and its simulated sensors behind the drivers' interface, so the record and deploy
commands run end to end with no hardware (``robot=mujoco teleop=expert drivers=sim``).

The robot speaks lerobot's SO-101 convention: observations ``<joint>.pos`` (degrees, gripper percent) and
one image per camera, actions ``<joint>.pos``. One ``send_action`` advances the physics by one control
period. Each simulated sensor publishes a frame of the scene when the simulated time crosses its next frame
time (its ``rate_hz``; default every control period), and, while the arm waits, the unchanged scene again
every period of wall time, as a real sensor keeps streaming. Frames are rendered on the control thread
(MuJoCo's renderer belongs to the thread that made it); the stream thread receives them like a driver's.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from lerobot.robots import Robot, RobotConfig
from lerobot.teleoperators import Teleoperator, TeleoperatorConfig

from omnivla.hardware.streams import Sample
from omnivla.sim.mujoco import so101


def motor_features() -> dict[str, type]:
    return dict.fromkeys(so101.FEATURE_NAMES, float)


def as_features(vector: np.ndarray) -> dict[str, float]:
    """Joint vector (degrees, gripper percent) -> lerobot's ``<joint>.pos`` values."""
    return {name: float(v) for name, v in zip(so101.FEATURE_NAMES, vector, strict=True)}


@RobotConfig.register_subclass("omnivla_mujoco_so101")
@dataclass
class MujocoSO101Config(RobotConfig):
    task: str = "thermal"  # thermal | mmwave | acoustic | pick_place
    seed: int = 0  # the first episode's placement; each reset_scene() draws the next
    image_size: tuple[int, int] = (96, 96)
    sim_cameras: list[str] = field(default_factory=lambda: ["top"])
    fps: int | None = None  # one command holds for 1/fps s of simulated time (None: 10)
    episode_length: int = 60  # the expert's plan length (commands)
    shift: str | None = None
    #: the sensor rigs (``{name: {plugin, **arguments}}``, as ``sensor=`` composes them)
    sensors: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: simulated frame rate per sensor (Hz); a sensor not named here publishes every control period
    sensor_hz: dict[str, float] = field(default_factory=dict)


class SimulatedSensorSource:
    """A simulated sensor as a driver: ``read()`` blocks until the robot publishes its next frame."""

    def __init__(self, name: str, timeout_s: float = 2.0) -> None:
        self.name, self.timeout_s = name, timeout_s
        self.description = f"simulated {name}"
        self._sample: Sample | None = None
        self.last_publish = float("-inf")  # time.monotonic() of the latest frame
        self._taken = 0
        self._published = 0
        self._cv = threading.Condition()
        self._stopped = False

    def publish(self, native: np.ndarray) -> None:
        with self._cv:
            self.last_publish = time.monotonic()
            self._sample, self._published = Sample(native, self.last_publish), self._published + 1
            self._cv.notify_all()

    def start(self) -> None:
        self._stopped = False

    def read(self) -> Sample:
        with self._cv:
            if not self._cv.wait_for(lambda: self._published > self._taken or self._stopped, self.timeout_s):
                raise TimeoutError(f"no frame for {self.timeout_s} s")
            if self._stopped:
                raise RuntimeError("stopped")
            self._taken = self._published
            return self._sample

    def stop(self) -> None:
        with self._cv:
            self._stopped = True
            self._cv.notify_all()


class MujocoSO101(Robot):
    """The benchmark's arm and scene as a lerobot robot (see the module docstring)."""

    config_class = MujocoSO101Config
    name = "omnivla_mujoco_so101"
    #: ``get_observation()`` also gives ``object_labels`` (the top camera's candidate labels, for the
    #: ``oracle`` segmenter); not a lerobot feature (lerobot would take an (H, W) array for a camera)
    provides_object_labels = True

    def __init__(self, config: MujocoSO101Config) -> None:
        super().__init__(config)
        from omnivla.sensors.rig import build_rig
        from omnivla.sim.mujoco.env import MujocoSim

        self.config = config
        self.plugins = {name: build_rig(name, rig) for name, rig in config.sensors.items()}
        self.sim = MujocoSim(
            self.plugins,
            tuple(config.image_size),
            config.episode_length,
            config.fps or 10,
            cameras=tuple(config.sim_cameras),
            shift=config.shift,
        )
        self.sources = {name: SimulatedSensorSource(name) for name in self.plugins}
        self.episode = None
        self.seed = int(config.seed)
        self._next_frame_t = dict.fromkeys(self.plugins, 0.0)
        self._last_command_at = float("-inf")

    @property
    def observation_features(self) -> dict:
        h, w = self.config.image_size
        return motor_features() | {camera: (h, w, 3) for camera in self.config.sim_cameras}

    @property
    def action_features(self) -> dict:
        return motor_features()

    @property
    def is_connected(self) -> bool:
        return self.episode is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def connect(self, calibrate: bool = True) -> None:
        self._start_episode()

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def sensor_source(self, name: str, **kwargs) -> SimulatedSensorSource:
        if name not in self.sources:
            raise ValueError(
                f"drivers.{name}: the simulated robot has no sensor '{name}' ({list(self.sources)})"
            )
        if kwargs:
            raise ValueError(f"drivers.{name}: a simulated sensor takes no arguments, got {sorted(kwargs)}")
        return self.sources[name]

    def get_observation(self) -> dict[str, Any]:
        live = self._live()
        self._publish_while_paused()
        state = live.state
        observation = as_features(state)
        for camera in self.config.sim_cameras:
            observation[camera] = live.cameras.rgb(live.data, camera, self.sim.image_size)
        observation["object_labels"] = live.labels()
        return observation

    def send_action(self, action: dict[str, Any]) -> dict[str, Any]:
        missing = [name for name in so101.FEATURE_NAMES if name not in action]
        if missing:
            raise KeyError(f"action: missing {missing}")
        vector = np.asarray([float(action[name]) for name in so101.FEATURE_NAMES], dtype=np.float32)
        self._live().command(vector)
        self._last_command_at = time.monotonic()
        self._publish()
        return action

    def expert_action(self) -> dict[str, float]:
        """The scripted expert's next command (its last one held once its plan is done)."""
        live = self._live()
        command = live.expert[min(live.t, len(live.expert) - 1)]
        return as_features(command)

    def reset_scene(self) -> None:
        """The next episode's scene (the next placement seed), the arm at home."""
        self._close_episode()
        self.seed += 1
        self._start_episode()

    @property
    def instruction(self) -> str:
        return self._live().layout.instruction

    def outcome(self) -> dict[str, bool]:
        live = self._live()
        return {
            "success": bool(live.success),
            "right_object": bool(live.right_object),
            "manipulation_done": bool(live.manipulation_done),
        }

    def disconnect(self) -> None:
        self._close_episode()
        for source in self.sources.values():
            source.stop()

    def _live(self):
        if self.episode is None:
            from lerobot.utils.errors import DeviceNotConnectedError

            raise DeviceNotConnectedError(f"{self} is not connected")
        return self.episode

    def _start_episode(self) -> None:
        self.episode = self.sim.start(self.config.task, self.seed)
        self._next_frame_t = dict.fromkeys(self.plugins, 0.0)
        self._publish()

    def _close_episode(self) -> None:
        if self.episode is not None:
            self.episode.close()
            self.episode = None

    def _period(self, name: str) -> float:
        rate = self.config.sensor_hz.get(name)
        return 1.0 / float(rate) if rate else 1.0 / self.sim.fps

    def _publish_while_paused(self) -> None:
        """Real sensors stream while the arm waits (the first chunk being computed): when no command came for
        a sensor's period of wall time, and its last frame is that old, it sends the unchanged scene again."""
        now = time.monotonic()
        waited = now - self._last_command_at
        due = [
            n
            for n in self.plugins
            if waited >= self._period(n) and now - self.sources[n].last_publish >= self._period(n)
        ]
        if due:
            frames = self.episode.raw_sensors()
            for name in due:
                self.sources[name].publish(frames[self.plugins[name].raw_key])

    def _publish(self) -> None:
        """Each sensor whose next frame time has come gets a frame of the current scene."""
        live = self.episode
        now = live.t / self.sim.fps
        due = [n for n in self.plugins if now + 1e-9 >= self._next_frame_t[n]]
        if not due:
            return
        frames = live.raw_sensors()
        for name in due:
            plugin = self.plugins[name]
            self.sources[name].publish(frames[plugin.raw_key])
            period = self._period(name)
            self._next_frame_t[name] += period * max(1, int((now - self._next_frame_t[name]) // period) + 1)


@TeleoperatorConfig.register_subclass("omnivla_expert")
@dataclass
class ScriptedExpertConfig(TeleoperatorConfig):
    pass


class ScriptedExpert(Teleoperator):
    """The benchmark's scripted IK expert as a leader arm: ``get_action`` is its next command for the scene
    of the robot it is attached to (``attach``; the record command attaches it to a ``MujocoSO101``)."""

    config_class = ScriptedExpertConfig
    name = "omnivla_expert"

    def __init__(self, config: ScriptedExpertConfig) -> None:
        super().__init__(config)
        self.robot: MujocoSO101 | None = None
        self._connected = False

    def attach(self, robot) -> None:
        if not hasattr(robot, "expert_action"):
            raise ValueError(f"teleop=expert drives the simulated robot only, not '{robot.name}'")
        self.robot = robot

    @property
    def action_features(self) -> dict:
        return motor_features()

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, calibrate: bool = True) -> None:
        self._connected = True

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_action(self) -> dict[str, float]:
        if self.robot is None:
            raise RuntimeError("the scripted expert is not attached to a simulated robot (attach(robot))")
        return self.robot.expert_action()

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        pass

    def disconnect(self) -> None:
        self._connected = False

"""Recording demonstrations from a robot, a teleoperator and the sensors into a LeRobotDataset, the way
``lerobot-record`` does it (episodes of ``episode_time_s`` at ``fps``, a reset phase between them, keyboard
control: right arrow ends the episode, left arrow re-records it, Esc stops), with the raw sensor streams and
their timing (``omnivla.hardware.arm``).

Nothing half-written is ever read: a session records into ``<root>.partial`` (a copy of the dataset when it
resumes one) and renames it over ``root`` when it ends. It ends cleanly on the last episode, on Esc, on
Ctrl-C and on a failing device alike: the episode under way is discarded, the episodes saved before it are
kept, and the error is raised after (naming the device). Only a killed process loses the session's
episodes, and never those of earlier sessions.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable, MutableMapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tqdm.auto import tqdm

from omnivla.hardware.arm import SensorArm

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DatasetSpec:
    repo_id: str
    root: Path
    fps: int = 15
    num_episodes: int = 10
    episode_time_s: float = 20.0
    reset_time_s: float = 5.0
    single_task: str | None = None  # the instruction of every episode
    tasks: Sequence[str] = ()  # or one per episode (cycled)
    use_video: bool = False


@dataclass
class RecordReport:
    root: Path
    episodes: int = 0  # saved this session
    frames: int = 0
    rerecorded: int = 0
    stale_frames: dict[str, int] = field(default_factory=dict)
    overruns: int = 0  # ticks that took longer than the period
    stopped: str | None = None  # why the session ended before num_episodes


def new_events() -> dict[str, bool]:
    return {"exit_early": False, "rerecord_episode": False, "stop_recording": False}


class Recorder:
    """Records ``spec.num_episodes`` episodes from ``arm`` driven by ``teleop``.

    ``events`` is lerobot's keyboard-event dict (``init_keyboard_listener``); tests set its flags from a
    teleoperator. ``on_tick`` (optional) is called after every recorded tick with the episode's tick index.
    """

    def __init__(
        self,
        arm: SensorArm,
        teleop,
        spec: DatasetSpec,
        resume: bool = False,
        events: MutableMapping[str, bool] | None = None,
        on_tick: Callable[[int], None] | None = None,
    ) -> None:
        self.arm, self.teleop, self.spec, self.resume = arm, teleop, spec, resume
        self.events = new_events() if events is None else events
        self.on_tick = on_tick
        self.root = Path(spec.root).expanduser().resolve()
        self.partial = self.root.with_name(self.root.name + ".partial")

    # ------------------------------------------------------------------------------------------ dataset
    def _open_dataset(self):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        old = self.root.with_name(self.root.name + ".old")
        if old.exists() and not self.root.exists():  # killed between the two renames of a resume
            old.rename(self.root)
        shutil.rmtree(self.partial, ignore_errors=True)  # a killed session's leftover
        features = self.arm.features(self.spec.use_video)
        if self.resume:
            if not (self.root / "meta" / "info.json").exists():
                raise FileNotFoundError(f"dataset.root: resume=true, but {self.root} holds no dataset")
            shutil.copytree(self.root, self.partial)
            dataset = LeRobotDataset.resume(self.spec.repo_id, root=self.partial)
            check_compatible(dataset, features, self.spec.fps, self.root)
            return dataset
        if self.root.exists():
            raise FileExistsError(
                f"dataset.root: {self.root} exists; resume=true adds episodes to it, or choose a new root"
            )
        return LeRobotDataset.create(
            self.spec.repo_id,
            self.spec.fps,
            root=self.partial,
            robot_type=self.arm.robot.name,
            features=features,
            use_videos=self.spec.use_video,
        )

    def _publish(self, report: RecordReport) -> None:
        if report.episodes == 0:
            shutil.rmtree(self.partial, ignore_errors=True)
            return
        if self.root.exists():  # resumed: swap the finished copy in
            old = self.root.with_name(self.root.name + ".old")
            shutil.rmtree(old, ignore_errors=True)
            self.root.rename(old)
            self.partial.rename(self.root)
            shutil.rmtree(old, ignore_errors=True)
        else:
            self.partial.rename(self.root)

    # ------------------------------------------------------------------------------------------ session
    def run(self) -> RecordReport:
        try:
            dataset = self._open_dataset()
        except BaseException:
            shutil.rmtree(self.partial, ignore_errors=True)
            raise
        report = RecordReport(self.root, stale_frames=dict.fromkeys(self.arm.streams, 0))
        error: BaseException | None = None
        try:
            self.teleop.connect()
            self.arm.connect()
            if hasattr(self.teleop, "attach"):
                self.teleop.attach(self.arm.robot)
            self._episodes(dataset, report)
        except BaseException as exc:  # the episode under way is discarded; the saved ones are kept
            error = exc
            report.stopped = f"{type(exc).__name__}: {exc}"
            dataset.clear_episode_buffer()
        finally:
            dataset.finalize()
            self.arm.disconnect()
            if self.teleop.is_connected:
                self.teleop.disconnect()
            self._publish(report)
        if error is not None:
            log.error(
                "recording stopped (%s); %d episode(s) of this session kept", report.stopped, report.episodes
            )
            raise error
        return report

    def _episodes(self, dataset, report: RecordReport) -> None:
        spec, events = self.spec, self.events
        with tqdm(total=spec.num_episodes, desc="episodes", unit="ep") as bar:
            while report.episodes < spec.num_episodes:
                if events["stop_recording"]:
                    report.stopped = "stopped from the keyboard"
                    return
                task = self._task(dataset.num_episodes)
                self._control(spec.episode_time_s, dataset, task, report)
                if events["rerecord_episode"]:
                    events["rerecord_episode"] = events["exit_early"] = False
                    dataset.clear_episode_buffer()
                    report.rerecorded += 1
                    log.info("re-recording episode %d", dataset.num_episodes)
                    self._reset()
                    continue
                if events["stop_recording"] and not dataset.has_pending_frames():
                    continue
                dataset.save_episode()
                report.episodes += 1
                bar.update()
                if report.episodes < spec.num_episodes and not events["stop_recording"]:
                    self._reset()

    def _task(self, episode_index: int) -> str:
        if self.spec.tasks:
            return str(self.spec.tasks[episode_index % len(self.spec.tasks)])
        if self.spec.single_task:
            return self.spec.single_task
        instruction = getattr(self.arm.robot, "instruction", None)
        if instruction:
            return str(instruction)  # the simulated scene's own instruction
        raise ValueError(
            "dataset.single_task: every episode needs its task text (or dataset.tasks: one per episode)"
        )

    def _control(self, seconds: float, dataset, task: str | None, report: RecordReport | None) -> None:
        """Teleoperate for ``seconds`` at the dataset's rate; record each tick when ``dataset`` is given."""
        period = 1.0 / self.spec.fps
        ticks = int(round(seconds * self.spec.fps))
        start = time.monotonic()
        for tick in range(ticks):
            if self.events["exit_early"]:
                self.events["exit_early"] = False
                return
            reading = self.arm.read()
            action = self.teleop.get_action()
            sent = self.arm.robot.send_action(action)
            if dataset is not None:
                frame = self.arm.frame(reading, sent, start)
                dataset.add_frame({**frame, "task": task})
                report.frames += 1
                for name, stale in reading.sensors.stale.items():
                    report.stale_frames[name] += int(stale)
                if self.on_tick is not None:
                    self.on_tick(tick)
            deadline = start + (tick + 1) * period
            if report is not None and time.monotonic() > deadline:
                report.overruns += 1
            time.sleep(max(0.0, deadline - time.monotonic()))

    def _reset(self) -> None:
        """Between episodes: a simulated robot draws its next scene; a real one is teleoperated back for
        ``reset_time_s`` while the operator resets the scene (nothing is recorded)."""
        reset_scene = getattr(self.arm.robot, "reset_scene", None)
        if reset_scene is not None:
            reset_scene()
        else:
            self._control(self.spec.reset_time_s, None, None, None)


def check_compatible(dataset, features: dict[str, dict], fps: int, root: Path) -> None:
    """Resuming adds episodes of the same features and rate, else an error naming what differs."""
    if dataset.fps != fps:
        raise ValueError(f"dataset.fps: {root} was recorded at {dataset.fps} fps, this session at {fps}")
    have = {k: v for k, v in dataset.meta.features.items() if not _is_default(k)}
    differ = sorted(
        k
        for k in set(have) | set(features)
        if k not in have or k not in features or tuple(have[k]["shape"]) != tuple(features[k]["shape"])
    )
    if differ:
        raise ValueError(
            f"resume: {root} has other features than this robot and these sensors: {differ} (record into a "
            "new dataset.root)"
        )


def _is_default(key: str) -> bool:
    from lerobot.utils.constants import DEFAULT_FEATURES

    return key in DEFAULT_FEATURES

"""The real-time control loop on an arm: at the control rate it reads an observation, executes the next action
of the current chunk, and meanwhile computes the next chunk in a background thread (lerobot's asynchronous
inference semantics: the robot never waits for the policy while it has actions left).

Safety, checked every tick, with the arm held where it is (its last safe command repeated) when a check
stops the loop:
* every action is clipped to the joint limits and to a maximum change per tick;
* a sensor stream older than ``max_age_s`` (or missing), or an observation that fails (a device unplugged),
  stops the loop;
* a non-finite action stops the loop;
* ``max_missed`` deadline misses in a row stop the loop.

A chunk computed from the observation of tick t arrives d ticks later; its first d actions are then in the
past and are skipped (as lerobot's asynchronous client drops actions older than the latest executed one), and
the rest replace the queue. With ``n_action_steps`` (deploy.py passes the checkpoint's, as evaluation executes
it) each chunk runs that many actions before the next takes over: the next one starts computing as many
ticks before that switch as the last computation took, and waits for it if it arrives early, so the arm
executes chunks as the policy was evaluated (whole chunks by default) without pausing for the policy.
Without it the next chunk starts at ``replan_at`` actions left and takes over on arrival (lerobot's
asynchronous client). With real-time chunking (``policy.rtc_enabled``, lerobot's RTC) the policy is
also given the not yet executed rest of the current chunk (normalised) and the expected delay, so the new
chunk continues it instead of jumping.

Each tick records how long the observation read, the action and the whole tick took; each chunk its sensor
pipeline steps and the policy (``OmniVLAPolicy.last_timings``) and its delay in ticks. :func:`summary` gives
p50/p99 and the missed deadlines.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


class Robot(Protocol):
    """What the loop drives: lerobot's ``Robot`` shape (``get_observation`` / ``send_action``), with the
    observation carrying ``timestamps`` (stream -> time.monotonic() of its latest frame)."""

    def get_observation(self) -> dict[str, Any]: ...

    def send_action(self, action: np.ndarray) -> None: ...


class Policy(Protocol):
    def reset(self) -> None: ...

    def predict_action_chunk(self, observation: Mapping[str, Any], **rtc: Any) -> np.ndarray: ...


@dataclass(frozen=True)
class SafetyLimits:
    low: np.ndarray
    high: np.ndarray
    max_step: np.ndarray  # the largest change of each action dimension per tick

    def apply(self, action: np.ndarray, last: np.ndarray | None) -> np.ndarray:
        action = np.clip(action, self.low, self.high)
        if last is not None:
            action = np.clip(action, last - self.max_step, last + self.max_step)
        return action.astype(np.float32)


@dataclass
class LoopReport:
    ticks: int = 0
    missed: int = 0
    stopped: str | None = None  # why the loop stopped early
    chunks: int = 0
    seconds: float = 0.0  # wall time of the ticks
    tick_s: list[float] = field(default_factory=list)
    read_s: list[float] = field(default_factory=list)
    stages_s: dict[str, list[float]] = field(default_factory=dict)
    delays: list[int] = field(default_factory=list)  # per chunk: ticks executed while it was computed
    rtc: bool = False


class ControlLoop:
    """``run(task, ticks)`` drives ``robot`` with ``policy`` at ``rate_hz``."""

    def __init__(
        self,
        policy: Policy,
        robot: Robot,
        limits: SafetyLimits,
        rate_hz: float = 15.0,
        max_age_s: float = 0.5,
        max_missed: int = 5,
        replan_at: int | None = None,
        n_action_steps: int | None = None,
    ) -> None:
        """``n_action_steps``: actions of each chunk executed before the next one takes over (at most the
        chunk). Without it, ``replan_at``: actions left in the chunk when the next one starts computing
        (default: half the chunk, as lerobot's asynchronous inference's threshold)."""
        if n_action_steps is not None and n_action_steps < 1:
            raise ValueError(f"n_action_steps must be at least 1, got {n_action_steps}")
        self.policy, self.robot, self.limits = policy, robot, limits
        self.period = 1.0 / float(rate_hz)
        self.max_age_s, self.max_missed, self.replan_at = max_age_s, max_missed, replan_at
        self.n_action_steps = n_action_steps
        self._switch_in = 0  # actions of the current chunk still to execute before the next takes over
        self._queue: list[np.ndarray] = []
        self._original: list[np.ndarray] | None = None  # the queue's actions, normalised (RTC's leftover)
        self._executed = 0
        self._worker: threading.Thread | None = None
        self._next: tuple[np.ndarray, np.ndarray | None, int] | None = None
        self._error: BaseException | None = None
        self._latency_s = 0.0
        self.rtc = bool(getattr(policy, "rtc_enabled", False))

    def _infer(
        self, observation: dict[str, Any], report: LoopReport, leftover: np.ndarray | None, started_at: int
    ) -> None:
        """``started_at``: actions executed when ``observation`` was read."""
        start = time.monotonic()
        try:
            kwargs = {}
            if self.rtc and leftover is not None:
                delay = math.ceil(self._latency_s / self.period)
                kwargs = {"inference_delay": delay, "prev_chunk_left_over": leftover}
            chunk = np.asarray(self.policy.predict_action_chunk(observation, **kwargs), dtype=np.float32)
            original = getattr(self.policy, "last_normalized_chunk", None)
            for stage, seconds in getattr(self.policy, "last_timings", {}).items():
                report.stages_s.setdefault(stage, []).append(seconds)
            self._latency_s = time.monotonic() - start
            self._next = (chunk, None if original is None else np.asarray(original), started_at)
        except BaseException as exc:  # reported on the control thread
            self._error = exc

    def _start_inference(self, observation: dict[str, Any], report: LoopReport) -> None:
        leftover = np.stack(self._original) if self.rtc and self._original else None
        args = (observation, report, leftover, self._executed)
        self._worker = threading.Thread(target=self._infer, args=args, daemon=True)
        self._worker.start()

    def run(self, task: str, ticks: int) -> LoopReport:
        report = LoopReport(rtc=self.rtc)
        self.policy.reset()
        observation = self._observe(task, report)
        self._infer(observation, report, None, 0)  # the first chunk before the arm moves
        self._take_chunk(report)
        if self._error is not None:
            raise self._error
        replan_at = len(self._queue) // 2 if self.replan_at is None else self.replan_at
        last: np.ndarray | None = None
        deadline = began = time.monotonic()
        missed_in_row = 0
        for _ in range(ticks):
            start = time.monotonic()
            try:
                observation = self._observe(task, report)
            except Exception as exc:  # a sensor or the arm failed (unplugged): hold, report
                report.stopped = f"observation failed: {exc}"
                break
            stale = self._stale(observation)
            if stale:
                report.stopped = stale
                break
            if self._error is not None:
                report.stopped = f"policy failed: {self._error!r}"
                break
            if self._worker is None and self._next_is_due(replan_at):
                self._start_inference(observation, report)
            if self._may_take_over():
                self._take_chunk(report)
            if not self._queue:  # nothing left: wait for the chunk being computed
                self._worker.join()
                self._take_chunk(report)
                if not self._queue:
                    report.stopped = (
                        f"policy failed: {self._error!r}"
                        if self._error is not None
                        else "the policy is too slow: its chunk arrived after its last action's time"
                    )
                    break
            action = self._queue.pop(0)
            if self._original:
                self._original.pop(0)
            self._executed += 1
            self._switch_in -= 1
            if self._may_take_over():
                self._take_chunk(report)
            if not np.isfinite(action).all():
                report.stopped = "non-finite action"
                break
            last = self.limits.apply(action, last)
            self.robot.send_action(last)
            report.ticks += 1
            report.tick_s.append(time.monotonic() - start)
            deadline += self.period
            wait = deadline - time.monotonic()
            if wait > 0:
                time.sleep(wait)
                missed_in_row = 0
            else:
                report.missed += 1
                missed_in_row += 1
                deadline = time.monotonic()
                if missed_in_row >= self.max_missed:
                    report.stopped = f"{missed_in_row} deadlines missed in a row"
                    break
        report.seconds = time.monotonic() - began
        if report.stopped and last is not None:
            self.robot.send_action(last)  # hold where it is
        if self._worker is not None:
            self._worker.join()
        return report

    def _take_chunk(self, report: LoopReport) -> None:
        """The computed chunk replaces the queue, less the actions whose time passed while it was computed."""
        if self._error is not None:
            return
        if self._next is not None:
            chunk, original, started_at = self._next
            delay = self._executed - started_at
            self._queue = list(chunk[delay:])
            self._original = None if original is None else list(original[delay:])
            report.delays.append(delay)
            self._switch_in = min(self.n_action_steps or len(chunk), len(chunk)) - delay
        self._next, self._worker = None, None
        report.chunks += 1

    def _next_is_due(self, replan_at: int) -> bool:
        """Time to start computing the next chunk: as many ticks before the switch as the last computation
        took (``n_action_steps``), or at ``replan_at`` actions left."""
        if self.n_action_steps is None:
            return len(self._queue) <= replan_at
        return self._switch_in <= max(1, math.ceil(self._latency_s / self.period))

    def _may_take_over(self) -> bool:
        """The next chunk has arrived, and the current one has run its ``n_action_steps`` (or it has none)."""
        arrived = self._worker is not None and not self._worker.is_alive() and self._next is not None
        return arrived and (self.n_action_steps is None or self._switch_in <= 0)

    def _observe(self, task: str, report: LoopReport) -> dict[str, Any]:
        start = time.monotonic()
        observation = dict(self.robot.get_observation())
        observation["task"] = task
        report.read_s.append(time.monotonic() - start)
        return observation

    def _stale(self, observation: Mapping[str, Any]) -> str | None:
        now = time.monotonic()
        for stream, stamp in (observation.get("timestamps") or {}).items():
            if stamp is None or now - stamp > self.max_age_s:
                age = "missing" if stamp is None else f"{now - stamp:.2f} s old"
                return f"stream '{stream}' is stale ({age}; limit {self.max_age_s} s)"
        return None


def summary(report: LoopReport, rate_hz: float) -> dict[str, Any]:
    """p50/p99 in milliseconds of each stage, the achieved rate and the missed deadlines."""

    def pct(values: list[float]) -> dict[str, float]:
        if not values:
            return {"p50_ms": float("nan"), "p99_ms": float("nan")}
        ms = np.asarray(values) * 1e3
        return {"p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99))}

    return {
        "ticks": report.ticks,
        "chunks": report.chunks,
        "missed_deadlines": report.missed,
        "missed_pct": 100.0 * report.missed / max(report.ticks, 1),
        "rtc": report.rtc,
        "chunk_delay_ticks": {
            "p50": float(np.percentile(report.delays, 50)) if report.delays else 0.0,
            "max": int(max(report.delays, default=0)),
        },
        "target_hz": rate_hz,
        "achieved_hz": report.ticks / report.seconds if report.seconds else 0.0,
        "stopped": report.stopped,
        "tick": pct(report.tick_s),
        "read": pct(report.read_s),
        "stages": {name: pct(values) for name, values in report.stages_s.items()},
    }


class SimulatedRobot:
    """The tabletop simulator behind the :class:`Robot` interface: native sensor frames, their timestamps,
    and absolute gripper commands (CI runs the loop end to end on it)."""

    def __init__(self, sim, task: str, seed: int) -> None:
        self.live = sim.start(task, seed)
        self.live.command(self.live.state)
        self.sent: list[np.ndarray] = []

    def get_observation(self) -> dict[str, Any]:
        observation = self.live.observation()
        now = time.monotonic()
        observation["timestamps"] = {k: now for k in observation if k.startswith("observation.sensors.")}
        return observation

    def send_action(self, action: np.ndarray) -> None:
        self.sent.append(np.asarray(action).copy())
        self.live.command(action)

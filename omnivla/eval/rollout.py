"""The runtime loop: observation -> policy -> action -> execution, the same for simulation and a robot.

An actor is anything with ``reset()`` and ``select_action(observation) -> (action_dim,)`` —
:class:`omnivla.inference.OmniVLAPolicy`, or :class:`ExpertActor` for checks. Actions are absolute
commands in the simulator's own space (the tabletop: gripper x, y, z, opening; MuJoCo SO-101: joint targets
in degrees and gripper percent); out-of-range ones are clipped and counted, a non-finite one fails the trial.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

from omnivla.eval.metrics import TrialResult
from omnivla.sim.tabletop import TabletopSim


class Actor(Protocol):
    def reset(self) -> None: ...

    def select_action(self, observation: Mapping[str, Any]) -> np.ndarray: ...


class ExpertActor:
    """Replays the scripted expert (privileged: it knows the target); an upper bound and a loop check."""

    def __init__(self, sim: TabletopSim) -> None:
        self.sim = sim
        self._traj: np.ndarray | None = None
        self._t = 0

    def start_episode(self, task: str, seed: int) -> None:
        self._traj = self.sim.expert_trajectory(task, seed)

    def reset(self) -> None:
        self._t = 0

    def select_action(self, observation: Mapping[str, Any]) -> np.ndarray:
        self._t += 1
        return self._traj[min(self._t, len(self._traj) - 1)]


def run_trial(
    actor: Actor, sim: TabletopSim, task: str, seed: int, max_steps: int, video: str | Path | None = None
) -> TrialResult:
    """One closed-loop trial; ``video``: an mp4 path for RGB | the policy's sensor images side by side."""
    live = sim.start(task, seed)
    try:
        return _run(actor, sim, live, task, seed, max_steps, video)
    finally:
        live.close()


def _run(actor, sim, live, task: str, seed: int, max_steps: int, video) -> TrialResult:
    if hasattr(actor, "start_episode"):
        actor.start_episode(task, seed)
    actor.reset()
    low, high = sim.action_bounds()
    result = TrialResult(task=task, seed=seed, steps=0, right_object=False, success=False)
    frames: list[np.ndarray] = []
    live.command(live.state)  # the episode's first observation, at the home pose
    for step in range(max_steps):
        observation = live.observation()
        action = np.asarray(actor.select_action(observation), dtype=np.float32).reshape(-1)
        if video is not None:
            frames.append(_video_frame(observation[sim.rgb_key], getattr(actor, "last_images", {})))
        if action.shape != low.shape or not np.isfinite(action).all():
            result.nonfinite_actions += 1
            result.failure = f"non-finite or malformed action at step {step}: {action.tolist()}"
            break
        clipped = np.clip(action, low, high)
        result.clipped_actions += int(not np.array_equal(clipped, action))
        live.command(clipped)
        result.steps = step + 1
        if live.success:
            break
    # plain bools: a simulator's numpy ones (np.bool_) would stop the trial's JSON from being written
    result.right_object = bool(live.right_object)
    result.manipulation = bool(live.manipulation_done)
    result.success = bool(live.success) and result.failure is None
    if not result.success and result.failure is None:
        result.failure = f"timeout after {result.steps} steps"
    if video is not None and frames:
        write_video(video, frames, sim.fps)
    return result


def _video_frame(rgb: np.ndarray, images: Mapping[str, np.ndarray]) -> np.ndarray:
    tiles = [rgb, *(img for img in images.values() if img.shape == rgb.shape)]
    return np.concatenate(tiles, axis=1)


def write_video(path: str | Path, frames: list[np.ndarray], fps: int, scale: int = 4) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w * scale, h * scale))
    if not writer.isOpened():
        raise OSError(f"cannot write video {path} (OpenCV has no mp4v encoder here)")
    try:
        for frame in frames:
            big = cv2.resize(frame, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
            writer.write(cv2.cvtColor(big, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return path

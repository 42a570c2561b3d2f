"""Act on what a robot provides: RGB frames, raw sensor frames, joint state and the task text.

``OmniVLAPolicy.from_pretrained(folder)`` rebuilds the sensor pipeline recorded in the checkpoint
(sensors, calibration, colormap ranges, representation, segmenter, prompter), so the raw frames of
docs/ARCHITECTURE.md ("Sensors") go through the same code as in training, then through lerobot's
processors and the policy.
Images of any size are accepted: sensor images are made at the RGB frame's size and the backbone resizes
with padding to its input resolution, as lerobot does.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from omnivla.backbones.loading import load_policy
from omnivla.backbones.sensor_step import pipeline_of, raw_frames
from omnivla.perception.pipeline import IMAGE_KEY_PREFIX, SensorPipeline
from omnivla.perception.samples import to_float_chw

MissingSensor = Literal["error", "blank"]


class OmniVLAPolicy:
    """A trained OmniVLA policy that takes raw observations; ``select_action`` per control step."""

    def __init__(
        self,
        policy,
        preprocessor,
        postprocessor,
        pipeline: SensorPipeline,
        missing_sensor: MissingSensor = "error",
        bf16: bool = True,
    ) -> None:
        if missing_sensor not in ("error", "blank"):
            raise ValueError(f"missing_sensor must be 'error' or 'blank', got '{missing_sensor}'")
        self.policy = policy
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        self.pipeline = pipeline
        self.missing_sensor = missing_sensor
        self.bf16 = bf16
        self.camera_keys = [k for k in policy.config.image_features if k not in pipeline.sensor_image_keys]
        #: what the last observation needed, e.g. {"blank_sensors": ["mmwave"]}; streams of sensors the
        #: checkpoint does not use are ignored
        self.last_flags: dict[str, list[str]] = {}
        self.last_images: dict[str, np.ndarray] = {}
        #: seconds of each stage of the last observation: the sensor pipeline's steps, then "policy"
        self.last_timings: dict[str, float] = {}
        #: the last chunk in the model's (normalised) action space: real-time chunking's leftover
        self.last_normalized_chunk: np.ndarray | None = None

    @classmethod
    def from_pretrained(
        cls,
        folder: str | Path,
        device: str | None = None,
        missing_sensor: MissingSensor = "error",
        prompt_refresh_s: float | None = None,
        segment_every: int = 1,
        n_action_steps: int | None = None,
        denoising_steps: int | None = None,
    ) -> OmniVLAPolicy:
        """The checkpoint's policy and sensor pipeline; ``prompt_refresh_s`` and ``segment_every`` set how the
        pipeline runs on a robot (:meth:`SensorPipeline.from_config`); ``n_action_steps``, how many actions of
        each predicted chunk :meth:`select_action` executes before it predicts the next, and
        ``denoising_steps``, how many flow-matching steps draw each chunk (null: the checkpoint's)."""
        policy, pre, post = load_policy(folder, device=device)
        if n_action_steps is not None:
            set_action_steps(policy, n_action_steps)
        if denoising_steps is not None:
            set_denoising_steps(policy, denoising_steps)
        try:
            pipeline = pipeline_of(
                policy.config.omnivla_pipeline, prompt_refresh_s=prompt_refresh_s, segment_every=segment_every
            )
        except ValueError as exc:
            raise ValueError(f"{folder}: {exc}") from exc
        return cls(policy, pre, post, pipeline, missing_sensor=missing_sensor)

    def close(self) -> None:
        """Stop background work (a refreshing prompter's thread); call when done with the policy."""
        close = getattr(self.pipeline.prompter, "close", None)
        if close is not None:
            close()

    def enable_rtc(self, execution_horizon: int = 10, max_guidance_weight: float = 10.0) -> None:
        """lerobot's real-time chunking (RTC): a chunk predicted while the previous one still executes is
        guided to continue its not yet executed actions (``predict_action_chunk(..., inference_delay,
        prev_chunk_left_over)``). Both backbones' flow-matching samplers support it."""
        if not hasattr(self.policy, "init_rtc_processor"):
            raise ValueError(f"rtc: the {type(self.policy).__name__} backbone has no real-time chunking")
        from lerobot.policies.rtc.configuration_rtc import RTCConfig

        self.policy.config.rtc_config = RTCConfig(
            execution_horizon=int(execution_horizon), max_guidance_weight=float(max_guidance_weight)
        )
        self.policy.init_rtc_processor()

    @property
    def rtc_enabled(self) -> bool:
        config = getattr(self.policy.config, "rtc_config", None)
        return config is not None and config.enabled

    def reset(self) -> None:
        """Call between episodes: clears the action queue (and temporal state of the segmenter)."""
        self.policy.reset()
        self.pipeline.reset()

    def _batch(self, observation: Mapping[str, Any]) -> dict[str, Any]:
        rgb_key = self.pipeline.rgb_key
        for key in (rgb_key, "observation.state", "task"):
            if key not in observation:
                raise KeyError(f"observation has no '{key}' (it has: {sorted(observation)})")
        rgb = _as_uint8_rgb(observation[rgb_key], rgb_key)
        raw, missing = raw_frames(self.pipeline, observation, self.missing_sensor)
        self.last_flags = {"blank_sensors": missing} if missing else {}
        task = str(observation["task"])
        self.last_timings = {}
        images = self.pipeline.images(rgb, raw, task, observation, self.last_timings)  # missing: blank
        self.last_images = images  # what the policy saw besides the cameras (videos, debugging)
        batch: dict[str, Any] = {"task": [task]}
        for key in self.camera_keys:
            batch[key] = to_float_chw(_as_uint8_rgb(observation[key], key) if key != rgb_key else rgb)[None]
        for name, image in images.items():
            batch[IMAGE_KEY_PREFIX + name] = to_float_chw(image)[None]
        state = torch.as_tensor(np.asarray(observation["observation.state"], dtype=np.float32))
        batch["observation.state"] = state[None]
        return batch

    def _autocast(self):
        """bf16 autocast on GPU (the paper's inference setting); a no-op on CPU."""
        cuda = next(self.policy.parameters()).is_cuda
        return torch.autocast("cuda", dtype=torch.bfloat16, enabled=cuda and self.bf16)

    @torch.no_grad()
    def predict_action_chunk(
        self,
        observation: Mapping[str, Any],
        inference_delay: int | None = None,
        prev_chunk_left_over: np.ndarray | None = None,
    ) -> np.ndarray:
        """(chunk, action_dim) unnormalised actions for this observation. With RTC enabled,
        ``inference_delay`` (control ticks this call takes) and ``prev_chunk_left_over`` (the previous chunk's
        not yet executed actions, normalised: from ``last_normalized_chunk``) guide the new chunk to continue
        them."""
        batch = self._batch(observation)
        kwargs: dict[str, Any] = {}
        if self.rtc_enabled and prev_chunk_left_over is not None and len(prev_chunk_left_over):
            device = next(self.policy.parameters()).device
            kwargs = {
                "inference_delay": int(inference_delay or 0),
                "prev_chunk_left_over": torch.as_tensor(
                    prev_chunk_left_over, dtype=torch.float32, device=device
                ),
            }
        start = time.perf_counter()
        with self._autocast():
            actions = self.policy.predict_action_chunk(self.preprocessor(batch), **kwargs)
        self.last_normalized_chunk = actions[0].float().cpu().numpy()
        chunk = self.postprocessor(actions.float())[0].cpu().numpy()
        self.last_timings["policy"] = time.perf_counter() - start
        return chunk

    @torch.no_grad()
    def select_action(self, observation: Mapping[str, Any]) -> np.ndarray:
        """The next (action_dim,) action; a new chunk is predicted when the queue is empty."""
        batch = self.preprocessor(self._batch(observation))
        with self._autocast():
            action = self.policy.select_action(batch)
        return self.postprocessor(action.float())[0].cpu().numpy()


def check_action_steps(
    n_action_steps: Any, chunk_size: int | None = None, key: str = "n_action_steps"
) -> int:
    """An integer from 1 to ``chunk_size`` (at least 1 while the chunk is not known yet: a training run's
    ``eval.n_action_steps``, checked before the fit)."""
    return _check_count(n_action_steps, key, chunk_size, "the checkpoint's chunk_size")


def _check_count(value: Any, key: str, most: int | None = None, most_is: str = "") -> int:
    """``value`` if it is a whole number from 1 (to ``most``, when given), else an error naming ``key``."""
    bound = f"from 1 to {most_is} {most}" if most else "of at least 1"
    whole = isinstance(value, int) and not isinstance(value, bool)
    if not (whole and 1 <= value <= (most or value)):
        raise ValueError(f"{key} must be an integer {bound}, got {value!r}")
    return value


def set_action_steps(policy, n_action_steps: int) -> None:
    """Execute ``n_action_steps`` actions of each chunk (1 re-plans every step, ``chunk_size`` runs the
    whole chunk open loop): lerobot's select_action queue reads the config on reset."""
    policy.config.n_action_steps = check_action_steps(n_action_steps, int(policy.config.chunk_size))
    policy.reset()


#: the config field each flow-matching policy reads its number of integration steps from, at every chunk
DENOISING_STEP_FIELDS = ("num_steps", "num_inference_steps")  # SmolVLA, Pi0


def check_denoising_steps(steps: Any, key: str = "denoising_steps") -> int:
    """A whole number of flow-matching steps, at least 1."""
    return _check_count(steps, key)


def set_denoising_steps(policy, steps: int) -> None:
    """Draw each chunk with ``steps`` Euler steps from noise to actions (more: a finer integration of the
    learned flow; fewer: less time per chunk, each step one pass of the action expert)."""
    field = _denoising_field(policy)
    if field is None:
        raise ValueError(
            f"denoising_steps: the checkpoint's policy ({policy.config.type}) has none of the step-count "
            f"fields {list(DENOISING_STEP_FIELDS)}"
        )
    setattr(policy.config, field, check_denoising_steps(steps))


def denoising_steps_of(policy) -> int | None:
    """The number of flow-matching steps each chunk is drawn in (None for a policy without them)."""
    field = _denoising_field(policy)
    return None if field is None else int(getattr(policy.config, field))


def _denoising_field(policy) -> str | None:
    return next((name for name in DENOISING_STEP_FIELDS if hasattr(policy.config, name)), None)


def _as_uint8_rgb(image: Any, key: str) -> np.ndarray:
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"'{key}' must be a uint8 (H, W, 3) RGB frame, got {array.dtype} {array.shape}")
    return array

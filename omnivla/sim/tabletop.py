"""Lightweight synthetic tabletop (no physics engine) with three tasks only a non-RGB sense can solve.

- ``thermal``: 2-3 identical cans, one cold (the others warm) -> "pick up the cold can and put it in the bowl"
- ``mmwave``: 2-3 identical closed cardboard boxes, one holds a (metal) object -> "open the box that has
  something inside"
- ``acoustic``: 2-3 identical cloths, one covers a ringing phone -> "pull the cloth off the ringing phone"

The RGB renderer draws only what a camera would see of the candidates, which is identical for all of them:
hidden contents (the item in a box, the phone under a cloth) and temperatures are never drawn, even after
manipulation, so the RGB stream carries no information about the hidden state. ``swap_hidden=True`` keeps
the placement and gives the hidden state to another candidate: frame 0 (before the expert moves) is
byte-identical, and every frame's RGB is a function of the visible geometry only.

A scripted expert with privileged knowledge moves the gripper through keyframes (approach, descend, grasp,
lift/move); state and action are float32 (x, y, z, opening), action = the next commanded state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from omnivla.sensors.base import SensorPlugin
from omnivla.sensors.scene import WORKSPACE, Gripper, Scene, SceneObject, Workspace
from omnivla.sim.scene import AMBIENT_C, PHONE_TONES_HZ, choose_hidden, place_apart, step_noise_seed

TASKS = ("thermal", "mmwave", "acoustic")
INSTRUCTIONS = {
    "thermal": "pick up the cold can and put it in the bowl",
    "mmwave": "open the box that has something inside",
    "acoustic": "pull the cloth off the ringing phone",
}
RGB_KEY = "observation.images.top"
LABELS_KEY = "observation.object_labels"

HOME = (0.0, -0.27, 0.25, 1.0)
#: z range of the gripper command (m); x/y come from the workspace, opening is [0, 1]
Z_RANGE = (0.0, 0.35)
TABLE_RGB = (120, 104, 88)
#: where candidates are placed (inside every sensor's field of view)
PLACEMENT = Workspace(xmin=-0.2, xmax=0.2, ymin=-0.15, ymax=0.2)
GRIPPABLE = {"thermal": "can", "mmwave": "lid", "acoustic": "cloth"}
#: how many candidates a scene has (drawn per scene); ``candidates=`` fixes it, e.g. 1 for a scene where RGB
#: alone says where to go (a diagnostic, never the benchmark)
CANDIDATES = (2, 3)

# Object kinds: footprint, height, look, radar amplitude. Temperatures and sounds are set per task.
_KINDS: dict[str, dict] = {
    "can": {
        "shape": "disc",
        "size": (0.033, 0.033),
        "z_top": 0.12,
        "rgb": (200, 48, 44),
        "radar_amplitude": 0.5,
    },
    "bowl": {
        "shape": "disc",
        "size": (0.075, 0.075),
        "z_top": 0.06,
        "rgb": (226, 226, 232),
        "radar_amplitude": 0.15,
    },
    "box": {
        "shape": "rect",
        "size": (0.062, 0.062),
        "z_top": 0.10,
        "rgb": (122, 86, 52),
        "radar_amplitude": 0.03,
    },
    "lid": {
        "shape": "rect",
        "size": (0.066, 0.066),
        "z_top": 0.105,
        "rgb": (188, 142, 92),
        "radar_amplitude": 0.02,
    },
    "item": {"shape": "disc", "size": (0.028, 0.028), "z_top": 0.05, "rgb": None, "radar_amplitude": 1.0},
    "cloth": {
        "shape": "rect",
        "size": (0.07, 0.062),
        "z_top": 0.025,
        "rgb": (72, 106, 166),
        "radar_amplitude": 0.01,
    },
    "phone": {"shape": "rect", "size": (0.03, 0.05), "z_top": 0.012, "rgb": None, "radar_amplitude": 0.3},
}


@dataclass
class Episode:
    """One expert episode; ``frames`` follow the dataset keys, ``scenes`` are the world snapshots per step."""

    task: str
    task_name: str
    seed: int
    target: int
    success: bool
    fps: int
    frames: list[dict[str, np.ndarray]] = field(default_factory=list)
    scenes: list[Scene] = field(default_factory=list)


@dataclass
class _Setup:
    objects: list[SceneObject]
    target: int
    keyframes: list[tuple[float, float, float, float]]
    weights: list[float]


class TabletopSim:
    """Runs scripted expert episodes and records RGB, state, action, every sensor's raw frame and masks."""

    def __init__(
        self,
        sensors: dict[str, SensorPlugin],
        image_size: tuple[int, int] = (64, 64),
        episode_length: int = 30,
        fps: int = 10,
        candidates: int | None = None,
    ) -> None:
        if episode_length < 2:
            raise ValueError(f"episode_length must be >= 2, got {episode_length}")
        self.candidates = check_candidates(candidates)
        self.sensors = dict(sensors)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.episode_length = int(episode_length)
        self.fps = int(fps)
        self.workspace = WORKSPACE
        self.rgb_key = RGB_KEY
        self._background = np.empty((*self.image_size, 3), dtype=np.uint8)
        self._background[:] = TABLE_RGB

    # ---------------------------------------------------------------------------------------------- public
    def run_episode(self, task: str, seed: int, swap_hidden: bool = False) -> Episode:
        """The scripted expert: its keyframe trajectory fed as commands to a :class:`LiveEpisode`."""
        live = self.start(task, seed, swap_hidden)
        traj = self.expert_trajectory(task, seed, swap_hidden)
        ep = Episode(INSTRUCTIONS[task], task, int(seed), live.setup.target, False, self.fps)
        for t in range(self.episode_length):
            live.command(traj[t])
            frame = live.frame()
            frame["action"] = traj[min(t + 1, self.episode_length - 1)].copy()
            ep.frames.append(frame)
            ep.scenes.append(live.scene)
        ep.success = live.success
        return ep

    def start(self, task: str, seed: int, swap_hidden: bool = False) -> LiveEpisode:
        """A new episode to step with commands (an expert's, or a policy's in closed-loop evaluation)."""
        if task not in TASKS:
            raise ValueError(f"unknown task '{task}'; tasks: {', '.join(TASKS)}")
        return LiveEpisode(self, task, int(seed), self._setup(task, seed, swap_hidden))

    def expert_trajectory(self, task: str, seed: int, swap_hidden: bool = False) -> np.ndarray:
        """(episode_length, 4) commanded states of the scripted expert (privileged: it knows the target)."""
        if task not in TASKS:
            raise ValueError(f"unknown task '{task}'; tasks: {', '.join(TASKS)}")
        setup = self._setup(task, seed, swap_hidden)
        return _interpolate(setup.keyframes, setup.weights, self.episode_length)

    def _setup(self, task: str, seed: int, swap_hidden: bool) -> _Setup:
        return _SETUPS[task](_task_rng(task, seed), swap_hidden, self.candidates)

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box commands are clipped to: the workspace, Z_RANGE, opening in [0, 1]."""
        w = self.workspace
        return (
            np.array([w.xmin, w.ymin, Z_RANGE[0], 0.0], np.float32),
            np.array([w.xmax, w.ymax, Z_RANGE[1], 1.0], np.float32),
        )

    def render_rgb(self, scene: Scene) -> np.ndarray:
        """Top-down RGB: visible objects bottom to top, then the gripper marker. Never uses hidden state."""
        img = self._background.copy()
        for obj in scene.by_height():
            if obj.rgb is not None:
                self._draw_object(img, obj)
        self._draw_gripper(img, scene.gripper)
        return img

    def render_labels(self, scene: Scene) -> np.ndarray:
        """uint8 (H, W): k where candidate k is the top-most visible object, 0 elsewhere."""
        lab = np.zeros(self.image_size, dtype=np.uint8)
        for obj in scene.by_height():
            if obj.rgb is not None:
                self._fill(lab, obj, int(obj.label), cv2.LINE_8)
        return lab

    # ------------------------------------------------------------------------------------------- drawing
    _SHIFT = 4  # cv2 sub-pixel bits

    def _px(self, x: float, y: float) -> tuple[int, int]:
        u, v = self.workspace.world_to_pixel(x, y, self.image_size)
        s = 1 << self._SHIFT
        return int(round(float(u) * s)), int(round(float(v) * s))

    def _len(self, d: float) -> int:
        return int(round(self.workspace.metres_to_pixels(d, self.image_size) * (1 << self._SHIFT)))

    def _fill(self, img: np.ndarray, obj: SceneObject, color, line: int, scale: float = 1.0) -> None:
        c = self._px(obj.x, obj.y)
        if obj.shape == "disc":
            cv2.circle(img, c, self._len(obj.size[0] * scale), color, -1, line, self._SHIFT)
        else:
            hx, hy = self._len(obj.size[0] * scale), self._len(obj.size[1] * scale)
            cv2.rectangle(img, (c[0] - hx, c[1] - hy), (c[0] + hx, c[1] + hy), color, -1, line, self._SHIFT)

    def _draw_object(self, img: np.ndarray, obj: SceneObject) -> None:
        rgb = obj.rgb
        dark = tuple(int(v * 0.7) for v in rgb)
        light = tuple(min(255, int(v * 1.2) + 20) for v in rgb)
        aa = cv2.LINE_AA
        if obj.name == "can":
            self._fill(img, obj, dark, aa)
            self._fill(img, obj, rgb, aa, 0.8)
            self._fill(img, obj, light, aa, 0.35)  # the can's top/tab
        elif obj.name == "bowl":
            self._fill(img, obj, rgb, aa)
            self._fill(img, obj, dark, aa, 0.7)
        elif obj.name == "lid":
            self._fill(img, obj, dark, aa)
            self._fill(img, obj, rgb, aa, 0.9)
            c, w = self._px(obj.x, obj.y), self._len(obj.size[0] * 0.9)
            cv2.line(img, (c[0] - w, c[1]), (c[0] + w, c[1]), (214, 196, 150), 1, aa, self._SHIFT)  # tape
        else:
            self._fill(img, obj, dark, aa)
            self._fill(img, obj, rgb, aa, 0.85)

    def _draw_gripper(self, img: np.ndarray, g: Gripper) -> None:
        c = self._px(g.x, g.y)
        size = 0.012 + 0.04 * max(g.z, 0.0)  # higher gripper -> larger marker (closer to the camera)
        cv2.circle(img, c, self._len(size), (40, 40, 40), 1, cv2.LINE_AA, self._SHIFT)
        half = self._len(0.006 + 0.018 * g.opening)
        fw, fh = self._len(0.004), self._len(0.01)
        for sx in (-1, 1):
            x = c[0] + sx * half
            cv2.rectangle(
                img, (x - fw, c[1] - fh), (x + fw, c[1] + fh), (30, 30, 30), -1, cv2.LINE_AA, self._SHIFT
            )

    @staticmethod
    def _grasp_candidate(objects: list[SceneObject], g: Gripper, kind: str) -> int | None:
        best, best_d = None, 0.035
        for i, o in enumerate(objects):
            d = float(np.hypot(o.x - g.x, o.y - g.y))
            if o.name == kind and d <= best_d and g.z <= o.z_top + 0.03:
                best, best_d = i, d
        return best


class LiveEpisode:
    """The simulator's state for one episode, advanced by commanded gripper states (x, y, z, opening).

    Closing the gripper over a grippable candidate grasps it; opening releases it. The same state machine
    runs the scripted expert (dataset generation) and a policy (closed-loop evaluation).
    """

    def __init__(self, sim: TabletopSim, task: str, seed: int, setup: _Setup) -> None:
        self.sim, self.task, self.seed, self.setup = sim, task, seed, setup
        self.objects = list(setup.objects)
        self.rest_z = [o.z_top for o in self.objects]
        self.attached: tuple[int, float, float, float] | None = None  # (index, dx, dy, grasp z)
        self.manipulated: list[int] = []  # candidates in the order they were first grasped
        self.state = np.asarray(setup.keyframes[0], dtype=np.float32)
        self.prev_open = float(self.state[3])
        self.t = -1
        self.scene: Scene | None = None

    def command(self, state: np.ndarray) -> None:
        """Move the gripper to ``state`` and apply grasp/release; advances time by one step."""
        self.t += 1
        self.state = np.asarray(state, dtype=np.float32).copy()
        g = Gripper(*(float(v) for v in self.state))
        objects = self.objects
        if self.attached is not None and g.opening > 0.5:  # release: the object rests where it is
            i = self.attached[0]
            objects[i] = objects[i].moved(z_top=self.rest_z[i])
            self.attached = None
        elif self.attached is None and g.opening <= 0.5 < self.prev_open:  # just closed: grasp what is below
            i = self.sim._grasp_candidate(objects, g, GRIPPABLE[self.task])
            if i is not None:
                self.attached = (i, objects[i].x - g.x, objects[i].y - g.y, g.z)
                if i not in self.manipulated:
                    self.manipulated.append(i)
        if self.attached is not None:
            i, dx, dy, gz = self.attached
            objects[i] = objects[i].moved(x=g.x + dx, y=g.y + dy, z_top=self.rest_z[i] + max(0.0, g.z - gz))
        self.prev_open = g.opening
        seed_t = step_noise_seed(self.seed, self.t, TASKS.index(self.task))
        self.scene = Scene(self.task, tuple(objects), g, AMBIENT_C, seed_t, self.sim.workspace)

    def close(self) -> None:
        """Nothing to release (a MuJoCo episode frees its renderers); the runtime loop calls it for both."""

    def frame(self) -> dict[str, np.ndarray]:
        """Dataset keys of this step (raw sensor streams in storage format), without ``action``."""
        frame = {
            RGB_KEY: self.sim.render_rgb(self.scene),
            "observation.state": self.state.copy(),
            LABELS_KEY: self.sim.render_labels(self.scene),
        }
        for sensor in self.sim.sensors.values():
            frame[sensor.raw_key] = sensor.to_storage(sensor.simulate(self.scene))
        return frame

    def observation(self) -> dict[str, object]:
        """What a robot provides at this step: RGB, native raw sensor frames, state, labels, task text."""
        obs: dict[str, object] = {
            RGB_KEY: self.sim.render_rgb(self.scene),
            "observation.state": self.state.copy(),
            LABELS_KEY: self.sim.render_labels(self.scene),
            "task": INSTRUCTIONS[self.task],
        }
        for sensor in self.sim.sensors.values():
            obs[sensor.raw_key] = sensor.simulate(self.scene)
        return obs

    @property
    def right_object(self) -> bool:
        """Stage 1: the first candidate grasped is the target."""
        return bool(self.manipulated) and self.objects[self.manipulated[0]].label == self.setup.target

    @property
    def manipulation_done(self) -> bool:
        """The task's manipulation done on the first candidate grasped, right or wrong: a policy that cannot
        tell the candidates apart (VLA-RGB) but has learned the motion scores here, not in ``success``."""
        if not self.manipulated:
            return False
        i = self.manipulated[0]
        return _goal_reached(self.task, self.setup, self.objects, self.rest_z, i, self.attached)

    @property
    def success(self) -> bool:
        """Stage 2 (the task): exactly the target was manipulated and the task's goal reached."""
        return _success(
            self.task, self.setup, self.objects, self.rest_z, set(self.manipulated), self.attached
        )


def check_candidates(candidates: int | None, key: str = "candidates") -> int | None:
    """``candidates`` (the config ``key``): None (the benchmark: 2 or 3 per scene) or a count from 1 to 3."""
    if candidates is None:
        return None
    whole = isinstance(candidates, int) and not isinstance(candidates, bool)
    if not whole or not 1 <= candidates <= max(CANDIDATES):
        raise ValueError(
            f"{key} must be null (the benchmark's {CANDIDATES[0]} or {CANDIDATES[1]} per scene) or a whole "
            f"number from 1 to {max(CANDIDATES)}, got {candidates!r}"
        )
    return candidates


def _candidate_count(rng: np.random.Generator, candidates: int | None) -> int:
    """The count is drawn either way, so a fixed count leaves the scene's other draws where they were."""
    drawn = int(rng.integers(CANDIDATES[0], CANDIDATES[1] + 1))
    return drawn if candidates is None else candidates


def _task_rng(task: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), TASKS.index(task)])


# ------------------------------------------------------------------------------------------------- tasks
def _kind(name: str, x: float, y: float, label: int = 0, **extra) -> SceneObject:
    return SceneObject(name=name, x=float(x), y=float(y), label=label, **{**_KINDS[name], **extra})


def _place(rng: np.random.Generator, radii: list[float], margin: float = 0.02) -> list[tuple[float, float]]:
    """Non-overlapping centres in PLACEMENT."""
    area = PLACEMENT
    return place_apart(
        rng, radii, margin, lambda g: (g.uniform(area.xmin, area.xmax), g.uniform(area.ymin, area.ymax))
    )


def _bounding_radius(name: str) -> float:
    return float(
        np.hypot(*_KINDS[name]["size"]) if _KINDS[name]["shape"] == "rect" else _KINDS[name]["size"][0]
    )


def _setup_thermal(rng: np.random.Generator, swap: bool, candidates: int | None) -> _Setup:
    n = _candidate_count(rng, candidates)
    pts = _place(rng, [_bounding_radius("can")] * n + [_bounding_radius("bowl")], margin=0.04)
    cold_c = float(rng.uniform(15.5, 18.0))
    warm_c = rng.uniform(36.0, 42.0, size=n)
    h = choose_hidden(rng, n, swap)
    cans = [
        _kind("can", *pts[i], label=i + 1, temperature_c=cold_c if i == h else float(warm_c[i]))
        for i in range(n)
    ]
    bowl = _kind("bowl", *pts[n])
    (cx, cy), (bx, by) = pts[h], pts[n]
    keys = [
        HOME,
        (cx, cy, 0.20, 1.0),
        (cx, cy, 0.075, 1.0),
        (cx, cy, 0.075, 0.0),
        (cx, cy, 0.22, 0.0),
        (bx, by, 0.22, 0.0),
        (bx, by, 0.15, 0.0),
        (bx, by, 0.15, 1.0),
        (bx, by, 0.22, 1.0),
    ]
    return _Setup([bowl, *cans], h + 1, keys, [5, 2, 1.5, 1.5, 3, 1.5, 1.2, 1.3])


def _setup_mmwave(rng: np.random.Generator, swap: bool, candidates: int | None) -> _Setup:
    n = _candidate_count(rng, candidates)
    pts = _place(rng, [_bounding_radius("lid")] * n, margin=0.03)
    offsets = rng.uniform(-0.02, 0.02, size=(n, 2))
    h = choose_hidden(rng, n, swap)
    objs = []
    for i, (x, y) in enumerate(pts):
        objs += [_kind("box", x, y, label=i + 1), _kind("lid", x, y, label=i + 1)]
    objs.append(_kind("item", pts[h][0] + offsets[h, 0], pts[h][1] + offsets[h, 1]))
    lx, ly = pts[h]
    keys = [
        HOME,
        (lx, ly, 0.20, 1.0),
        (lx, ly, 0.11, 1.0),
        (lx, ly, 0.11, 0.0),
        (lx, ly, 0.30, 0.0),
        (lx, ly, 0.30, 0.0),
    ]
    return _Setup(objs, h + 1, keys, [5, 2, 1.5, 3, 2.5])


def _setup_acoustic(rng: np.random.Generator, swap: bool, candidates: int | None) -> _Setup:
    n = _candidate_count(rng, candidates)
    pts = _place(rng, [_bounding_radius("cloth")] * n, margin=0.03)
    offsets = rng.uniform(-0.01, 0.01, size=(n, 2))
    phases = tuple(float(p) for p in rng.uniform(0, 2 * np.pi, size=len(PHONE_TONES_HZ)))
    h = choose_hidden(rng, n, swap)
    phone = _kind(
        "phone",
        pts[h][0] + offsets[h, 0],
        pts[h][1] + offsets[h, 1],
        tones_hz=PHONE_TONES_HZ,
        sound_amplitude=1.0,
        tone_phases=phases,
    )
    cloths = [_kind("cloth", x, y, label=i + 1) for i, (x, y) in enumerate(pts)]
    cx, cy = pts[h]
    ey = max(cy - 0.17, WORKSPACE.ymin + 0.03)
    keys = [
        HOME,
        (cx, cy, 0.15, 1.0),
        (cx, cy, 0.03, 1.0),
        (cx, cy, 0.03, 0.0),
        (cx, ey, 0.06, 0.0),
        (cx, ey, 0.06, 0.0),
    ]
    return _Setup([phone, *cloths], h + 1, keys, [5, 2, 1.5, 3, 2.5])


_SETUPS = {"thermal": _setup_thermal, "mmwave": _setup_mmwave, "acoustic": _setup_acoustic}


def _interpolate(keys: list[tuple[float, ...]], weights: list[float], length: int) -> np.ndarray:
    """Piecewise-linear trajectory through the keyframes, segment durations proportional to ``weights``."""
    k = np.asarray(keys, dtype=np.float64)
    bounds = np.rint(np.concatenate([[0], np.cumsum(weights)]) / np.sum(weights) * (length - 1))
    t = np.arange(length)
    out = np.stack([np.interp(t, bounds, k[:, j]) for j in range(k.shape[1])], axis=1)
    return out.astype(np.float32)


def _success(
    task: str, setup: _Setup, objects: list[SceneObject], rest_z: list[float], manipulated: set[int], attached
) -> bool:
    """Did the expert manipulate exactly the target candidate and reach the task's goal?"""
    labels = {objects[i].label for i in manipulated}
    if labels != {setup.target}:
        return False
    (i,) = manipulated
    return _goal_reached(task, setup, objects, rest_z, i, attached)


def _goal_reached(
    task: str, setup: _Setup, objects: list[SceneObject], rest_z: list[float], i: int, attached
) -> bool:
    """The task's manipulation done on candidate ``i``, whichever it is: in the bowl and released (thermal),
    lid lifted (mmwave), cloth pulled off its place (acoustic)."""
    obj = objects[i]
    if task == "thermal":
        bowl = next(o for o in objects if o.name == "bowl")
        return attached is None and bool(
            np.hypot(obj.x - bowl.x, obj.y - bowl.y) < bowl.size[0] - obj.size[0] / 2
        )
    if task == "mmwave":
        return obj.z_top - rest_z[i] > 0.1
    start = setup.objects[i]
    moved = np.hypot(obj.x - start.x, obj.y - start.y)
    return bool(moved > obj.size[1] + _KINDS["phone"]["size"][1])

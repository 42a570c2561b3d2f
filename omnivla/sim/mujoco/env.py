"""The MuJoCo SO-101 benchmark: episodes stepped by joint commands, cameras, sensors, success.

``MujocoSim`` has the lightweight tabletop's interface (``start``, ``run_episode``, ``expert_trajectory``,
``fps``, ``sensors``, ``action_bounds``), so recording, training and the runtime loop of
``omnivla.eval.rollout`` drive either. Physics runs at 200 Hz under position servos; one command holds for
1/fps s. Grasps are kinematic: closing the gripper within 3 cm of a grippable candidate's grasp point
attaches it to the jaws (a free body follows them rigidly, a lid turns about its hinge), opening releases it
to physics. This keeps the scripted experts near 100% and leaves what is measured (choosing the right object
from the sensor) to the policy; contact-rich grasping is future work.

Sensors: every raw frame comes from the plugins' forward models. The thermal camera renders a segmentation
image from its own mount in the scene and gives each geom its object's temperature and emissivity
(``omnivla.sensors.thermal_model``); the radar and microphone array read the objects' poses (the hidden item
through the box wall, the phone under the cloth). Masks for the ``oracle`` segmenter come from the top
camera's segmentation render.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from omnivla.perception.segmenter import OBJECT_LABELS_KEY
from omnivla.sensors.base import SensorPlugin
from omnivla.sensors.scene import (
    TEMPERATURE_RENDER,
    WORKSPACE,
    Gripper,
    Scene,
    SceneObject,
    TemperatureCamera,
)
from omnivla.sensors.thermal_model import render as render_thermal
from omnivla.sim.mujoco import so101
from omnivla.sim.mujoco.expert import OutOfReach, plan
from omnivla.sim.mujoco.ik import InverseKinematics
from omnivla.sim.mujoco.render import Cameras, import_mujoco
from omnivla.sim.mujoco.scenes import (
    TASKS,
    Layout,
    PlacementError,
    SimObject,
    make_layout,
    scene_xml,
)
from omnivla.sim.scene import AMBIENT_C, step_noise_seed
from omnivla.sim.tabletop import Episode

CAMERAS = ("top", "front", "wrist")
GRASP_RADIUS = 0.03
#: the arm's servos run warm; the thermal camera sees them
ARM_TEMPERATURE_C = 31.0
MAX_ATTEMPTS = 20


def camera_key(camera: str) -> str:
    return f"observation.images.{camera}"


class MujocoSim:
    """Episodes of the benchmark's tasks with the given sensors, cameras and image size."""

    def __init__(
        self,
        sensors: dict[str, SensorPlugin],
        image_size: tuple[int, int] = (96, 96),
        episode_length: int = 60,
        fps: int = 10,
        cameras: tuple[str, ...] = ("top",),
        shift: str | None = None,
    ) -> None:
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown or not cameras:
            raise ValueError(f"cameras: unknown {unknown}; choose from {', '.join(CAMERAS)}")
        if episode_length < 10:
            raise ValueError(f"episode_length must be >= 10 for the experts' plans, got {episode_length}")
        self.sensors = dict(sensors)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.episode_length = int(episode_length)
        self.fps = int(fps)
        self.cameras = tuple(cameras)
        self.shift = shift
        self.workspace = WORKSPACE
        self.rgb_key = camera_key(self.cameras[0])
        self.sensors_by_key = {s.raw_key: s for s in self.sensors.values()}

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return so101.action_bounds()

    def start(self, task: str, seed: int, swap_hidden: bool = False) -> MujocoEpisode:
        """A new episode at the home pose (the first placement whose expert plan is in reach)."""
        if task not in TASKS:
            raise ValueError(f"unknown task '{task}'; tasks: {', '.join(TASKS)}")
        last: Exception | None = None
        for attempt in range(MAX_ATTEMPTS):
            try:
                layout = make_layout(task, seed, self.shift, swap_hidden, attempt)
            except PlacementError as exc:
                last = exc
                continue
            episode = MujocoEpisode(self, layout)
            try:
                episode.expert = plan(layout, episode.ik, self.episode_length)
                return episode
            except OutOfReach as exc:
                last = exc
                episode.close()
        raise RuntimeError(
            f"no reachable placement for {task} seed {seed} in {MAX_ATTEMPTS} attempts: {last}"
        )

    def expert_trajectory(self, task: str, seed: int, swap_hidden: bool = False) -> np.ndarray:
        episode = self.start(task, seed, swap_hidden)
        episode.close()
        return episode.expert

    def run_episode(self, task: str, seed: int, swap_hidden: bool = False) -> Episode:
        """The scripted expert's episode; frame t holds the observation before action t."""
        live = self.start(task, seed, swap_hidden)
        try:
            ep = Episode(live.layout.instruction, task, int(seed), live.layout.target, False, self.fps)
            traj = live.expert
            for t in range(self.episode_length):
                frame = live.frame()
                frame["action"] = traj[t].copy()
                ep.frames.append(frame)
                live.command(traj[t])
            ep.success = live.success
            return ep
        finally:
            live.close()


class MujocoEpisode:
    """One episode's physics, cameras, grasp state and sensors, advanced by 6-D joint commands."""

    def __init__(self, sim: MujocoSim, layout: Layout) -> None:
        mujoco = import_mujoco()
        self.mujoco, self.sim, self.layout = mujoco, sim, layout
        self.thermal = thermal = _thermal_plugin(sim.sensors)
        thermal_cam = None if thermal is None else dataclasses.asdict(thermal.pinhole())
        self.model = mujoco.MjModel.from_xml_string(scene_xml(layout, thermal_cam))
        self.data = mujoco.MjData(self.model)
        self.ik = InverseKinematics(self.model, "tcp", so101.ARM_JOINTS)
        self.cameras = Cameras(self.model)
        self.expert: np.ndarray | None = None
        self._arm_qpos = np.array([self.model.jnt_qposadr[self.model.joint(j).id] for j in so101.ARM_JOINTS])
        self._grip_qpos = self.model.jnt_qposadr[self.model.joint(so101.GRIPPER_JOINT).id]
        self._tcp = self.model.site("tcp").id
        self._bodies = {o.name: self.model.body(o.name).id for o in layout.objects}
        self._label_of_geom = self._geom_lookup(lambda o: o.label if not o.hidden else 0)
        self._thermal_sources = self._thermal_geoms()
        self._substeps = max(1, int(round(1.0 / (sim.fps * self.model.opt.timestep))))
        self.data.qpos[self._arm_qpos] = so101.HOME_RAD
        self.data.qpos[self._grip_qpos] = so101.GRIPPER_TRAVEL_M
        self.data.ctrl[:5] = so101.HOME_RAD
        self.data.ctrl[5] = so101.GRIPPER_TRAVEL_M
        mujoco.mj_forward(self.model, self.data)
        self.attached: tuple[SimObject, np.ndarray, np.ndarray] | None = None  # object, rel pos, rel quat
        self.manipulated: list[SimObject] = []
        self._prev_open = 1.0
        self.t = 0

    # ------------------------------------------------------------------------------------------ stepping
    @property
    def state(self) -> np.ndarray:
        """Measured joints: degrees, gripper percent open (the lerobot SO-101 convention)."""
        q = self.data.qpos[self._arm_qpos]
        return so101.to_action(q, self.data.qpos[self._grip_qpos] / so101.GRIPPER_TRAVEL_M)

    def command(self, action: np.ndarray) -> None:
        """Hold joint targets ``action`` (degrees, percent) for one control period; grasp or release."""
        arm, opening = so101.from_action(action)
        self.data.ctrl[:5] = arm
        self.data.ctrl[5] = np.clip(opening, 0.0, 1.0) * so101.GRIPPER_TRAVEL_M
        if self.attached is not None and opening > 0.5:
            self.attached = None
        elif self.attached is None and opening <= 0.5 < self._prev_open:
            self._try_grasp()
        self._prev_open = opening
        for _ in range(self._substeps):
            self._follow()
            self.mujoco.mj_step(self.model, self.data)
        self._follow()
        self.mujoco.mj_forward(self.model, self.data)
        self.t += 1

    def _tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        quat = np.zeros(4)
        self.mujoco.mju_mat2Quat(quat, self.data.site_xmat[self._tcp])
        return self.data.site_xpos[self._tcp].copy(), quat

    def grasp_point(self, obj: SimObject) -> np.ndarray:
        b = self._bodies[obj.name]
        return self.data.xpos[b] + self.data.xmat[b].reshape(3, 3) @ np.asarray(obj.grasp)

    def _try_grasp(self) -> None:
        tcp, quat = self._tcp_pose()
        best, best_d = None, GRASP_RADIUS
        for obj in self.layout.grippable:
            d = float(np.linalg.norm(self.grasp_point(obj) - tcp))
            if d <= best_d:
                best, best_d = obj, d
        if best is None:
            return
        b = self._bodies[best.name]
        inv = np.zeros(4)
        self.mujoco.mju_negQuat(inv, quat)
        rel_pos, rel_quat = np.zeros(3), np.zeros(4)
        self.mujoco.mju_rotVecQuat(rel_pos, self.data.xpos[b] - tcp, inv)
        self.mujoco.mju_mulQuat(rel_quat, inv, self.data.xquat[b])
        self.attached = (best, rel_pos, rel_quat)
        if best not in self.manipulated:
            self.manipulated.append(best)

    def _follow(self) -> None:
        """Kinematic attachment: the grasped body follows the jaws."""
        if self.attached is None:
            return
        obj, rel_pos, rel_quat = self.attached
        tcp, quat = self._tcp_pose()
        if obj.joint == "hinge":
            j = self.model.joint(f"{obj.name}_hinge")
            hinge = np.asarray(obj.xyz)
            d = tcp - hinge
            angle = np.arctan2(d[2] - obj.grasp[2], d[1])
            angle = float(np.clip(angle, *self.model.jnt_range[j.id]))
            self.data.qpos[self.model.jnt_qposadr[j.id]] = angle
            self.data.qvel[self.model.jnt_dofadr[j.id]] = 0.0
            return
        j = self.model.body_jntadr[self._bodies[obj.name]]
        adr, dof = self.model.jnt_qposadr[j], self.model.jnt_dofadr[j]
        pos, q = np.zeros(3), np.zeros(4)
        self.mujoco.mju_rotVecQuat(pos, rel_pos, quat)
        self.mujoco.mju_mulQuat(q, quat, rel_quat)
        self.data.qpos[adr : adr + 3] = tcp + pos
        self.data.qpos[adr + 3 : adr + 7] = q
        self.data.qvel[dof : dof + 6] = 0.0

    # ------------------------------------------------------------------------------------- observations
    def _geom_lookup(self, value) -> np.ndarray:
        """geom id -> value(object of its body) (0 for geoms of no layout object)."""
        by_body = {self._bodies[o.name]: value(o) for o in self.layout.objects}
        # a lid and its box are one candidate: the box body is labelled too
        return np.array([by_body.get(int(b), 0) for b in self.model.geom_bodyid], dtype=np.int64)

    def labels(self, hw: tuple[int, int] | None = None) -> np.ndarray:
        """uint8 (H, W): candidate k where it is the top-most thing the top camera sees, 0 elsewhere."""
        ids = self.cameras.segmentation(self.data, "top", hw or self.sim.image_size)
        lab = np.where(ids >= 0, self._label_of_geom[np.maximum(ids, 0)], 0)
        return lab.astype(np.uint8)

    def images(self) -> dict[str, np.ndarray]:
        return {camera_key(c): self.cameras.rgb(self.data, c, self.sim.image_size) for c in self.sim.cameras}

    def scene(self) -> Scene:
        """The objects' current poses with everything the sensors' forward models read."""
        objs = []
        for o in self.layout.objects:
            b = self._bodies[o.name]
            if o.kind == "lid":  # the plate's centre, not the hinge
                g = self.model.body_geomadr[b]
                x, y, z = self.data.geom_xpos[g]
                z_top = z + 0.003
            else:
                x, y, z = self.data.xpos[b]
                z_top = z + (o.height if o.kind in ("bin", "box") else o.height / 2)
            objs.append(
                SceneObject(
                    name=o.kind,
                    shape="disc" if o.disc else "rect",
                    x=float(x),
                    y=float(y),
                    size=o.half,
                    z_top=float(z_top),
                    label=o.label,
                    temperature_c=o.temperature_c,
                    emissivity=o.emissivity,
                    radar_amplitude=o.radar_amplitude,
                    radar_material=o.radar_material,
                    tones_hz=o.tones_hz,
                    sound_amplitude=o.sound_amplitude,
                    tone_phases=o.tone_phases,
                )
            )
        tcp, _ = self._tcp_pose()
        g = Gripper(float(tcp[0]), float(tcp[1]), float(tcp[2]), float(self.state[5] / 100.0))
        seed_t = step_noise_seed(self.layout.seed, self.t, TASKS.index(self.layout.task))
        return Scene(self.layout.task, tuple(objs), g, AMBIENT_C, seed_t, WORKSPACE)

    def raw_sensors(self) -> dict[str, np.ndarray]:
        """Native raw frame per raw key (thermal through the segmentation render)."""
        scene = self.scene()
        return {
            s.raw_key: self._thermal(s, scene.noise_seed) if s is self.thermal else s.simulate(scene)
            for s in self.sim.sensors.values()
        }

    def _thermal_geoms(self) -> list[tuple[np.ndarray, float, float]]:
        """(geom ids, °C, emissivity) of all not at ambient: the arm's servos, then warm or cold objects."""
        sources = [(np.flatnonzero(self.model.geom_group == 1), ARM_TEMPERATURE_C, 0.9)]
        for o in self.layout.objects:
            if o.temperature_c is not None:
                geoms = np.flatnonzero(self.model.geom_bodyid == self._bodies[o.name])
                sources.append((geoms, o.temperature_c, o.emissivity))
        return sources

    def _thermal(self, sensor, noise_seed: int) -> np.ndarray:
        s = 2  # supersampling, as the plugin's own forward model
        ids = self.cameras.segmentation(
            self.data, "thermal", (sensor.rows * s, sensor.cols * s), physical=True
        )
        rng = np.random.default_rng([noise_seed, zlib.crc32(b"thermal")])
        celsius = render_thermal(
            (sensor.rows, sensor.cols),
            [np.isin(ids, geoms) for geoms, _, _ in self._thermal_sources],
            [t for _, t, _ in self._thermal_sources],
            [e for _, _, e in self._thermal_sources],
            AMBIENT_C,
            supersample=s,
            blur_sigma_px=sensor.blur_sigma_px,
            netd_c=sensor.noise_c,
            rng=rng,
        )
        return sensor.native_from_celsius(celsius)

    def frame(self) -> dict[str, np.ndarray]:
        """Dataset keys of this step (raw sensor streams in storage format), without ``action``."""
        return self._observe(storage=True)

    def observation(self) -> dict[str, object]:
        """What a robot provides: camera images, native raw sensor frames, joint state, labels, task text."""
        return self._observe(storage=False) | {"task": self.layout.instruction}

    def _observe(self, storage: bool) -> dict:
        out = {**self.images(), "observation.state": self.state, OBJECT_LABELS_KEY: self.labels()}
        for key, native in self.raw_sensors().items():
            out[key] = self.sim.sensors_by_key[key].to_storage(native) if storage else native
        return out

    # ------------------------------------------------------------------------------------------ outcome
    def lid_angle(self, obj: SimObject) -> float:
        j = self.model.joint(f"{obj.name}_hinge").id
        return float(self.data.qpos[self.model.jnt_qposadr[j]])

    @property
    def right_object(self) -> bool:
        """Stage 1: the first candidate grasped is the target."""
        return bool(self.manipulated) and self.manipulated[0].label == self.layout.target

    @property
    def success(self) -> bool:
        """Stage 2 (the task): only the target was manipulated and the task's goal is reached.

        thermal / pick_place: released inside the bin; mmwave: the lid open past 57°; acoustic: released with
        at most a quarter of the phone still covered.
        """
        if {o.label for o in self.manipulated} != {self.layout.target}:
            return False
        return self._goal_reached(self.manipulated[0])

    @property
    def manipulation_done(self) -> bool:
        """The task's manipulation done on the first candidate grasped, right or wrong (for a wrong cloth:
        the place it covered uncovered), so a policy that only learned the motion is seen to have it."""
        return bool(self.manipulated) and self._goal_reached(self.manipulated[0])

    def _goal_reached(self, obj: SimObject) -> bool:
        b = self._bodies[obj.name]
        task = self.layout.task
        if task in ("thermal", "pick_place"):
            bin_ = self.layout.by_name("bin")
            d = np.abs(self.data.xpos[b][:2] - np.asarray(bin_.xyz[:2]))
            return (
                self.attached is None
                and bool((d < bin_.half[0] - 0.5 * obj.half[0]).all())
                and bool(self.data.xpos[b][2] < 0.12)
            )
        if task == "mmwave":
            return self.lid_angle(obj) > 1.0
        phone = self.layout.by_name("phone")
        if obj.label != self.layout.target:  # what a wrong cloth covered: a phone-sized patch at its start
            phone = dataclasses.replace(phone, xyz=(obj.xyz[0], obj.xyz[1], phone.xyz[2]))
        return self.attached is None and covered_fraction(self.data.xpos[b][:2], obj.half, phone) <= 0.25

    def close(self) -> None:
        self.cameras.close()


def covered_fraction(cloth_xy: np.ndarray, cloth_half: tuple[float, float], phone: SimObject) -> float:
    """Share of the phone's footprint still under the cloth (axis-aligned rectangles)."""
    overlap = [
        max(0.0, min(c + hc, p + hp) - max(c - hc, p - hp))
        for c, hc, p, hp in zip(cloth_xy, cloth_half, phone.xyz[:2], phone.half, strict=True)
    ]
    return float(overlap[0] * overlap[1] / (4 * phone.half[0] * phone.half[1]))


def _thermal_plugin(sensors: dict[str, SensorPlugin]) -> TemperatureCamera | None:
    """The sensor that asks for a temperature render (``TEMPERATURE_RENDER``), if any; one per scene."""
    found = [s for s in sensors.values() if TEMPERATURE_RENDER in s.renders]
    if len(found) > 1:
        raise ValueError(f"sim=mujoco renders one thermal camera; {len(found)} sensors ask for one")
    if found and not isinstance(found[0], TemperatureCamera):
        raise TypeError(
            f"sensor '{found[0].registry_name}' declares {TEMPERATURE_RENDER} but does not implement "
            "omnivla.sensors.scene.TemperatureCamera (pinhole(), native_from_celsius(), blur_sigma_px, "
            "noise_c)"
        )
    return found[0] if found else None

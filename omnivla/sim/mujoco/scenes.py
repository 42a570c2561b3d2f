"""Task layouts of the MuJoCo benchmark: which objects, where, which one is the target, and the MJCF.

Every candidate of a task looks the same to the RGB cameras; what tells them apart (a can's temperature, the
metal item inside a box, the ringing phone under a cloth) lives in fields only the sensors read. Hidden
objects sit in geom group 3, which the RGB cameras never draw, and do not collide, so they cannot move what
the cameras see. ``swap_hidden`` keeps the placement and gives the hidden state to another candidate.

Shifts (the paper's generalisation study): ``drink`` (a bottle instead of a can), ``foam`` (foam boxes instead
of cardboard), ``towel`` (a towel instead of a T-shirt). ``pick_place`` is the generic corpus task: everyday
objects of different colours, one named in the instruction, put into the bin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from omnivla.sim.mujoco import so101
from omnivla.sim.scene import PHONE_TONES_HZ, choose_hidden, place_apart

TASKS = ("thermal", "mmwave", "acoustic", "pick_place")
SHIFTS = ("drink", "foam", "towel")
BASE_XY = (0.0, -0.24)
#: reach annulus (m from the base axis) where candidates are placed; IK feasibility is checked as well
REACH = (0.13, 0.2)
TABLE_RGBA = (120 / 255, 104 / 255, 88 / 255, 1.0)
TOP_CAMERA_HEIGHT = 0.85
PICK_OBJECTS = {  # name: (shape, half sizes, rgba)
    "red cube": ("box", (0.02, 0.02, 0.02), (0.85, 0.15, 0.12, 1)),
    "green cylinder": ("cylinder", (0.02, 0.03), (0.15, 0.65, 0.25, 1)),
    "blue ball": ("sphere", (0.022,), (0.15, 0.3, 0.85, 1)),
    "yellow banana": ("capsule", (0.014, 0.03), (0.95, 0.85, 0.2, 1)),
}


@dataclass
class SimObject:
    """One body of a layout. ``label``: 1-based candidate number (0: not a candidate).

    ``half`` are the footprint half extents (hx, hy) and ``height`` the object's height, used by the sensors'
    forward models; ``grasp`` is the grasp point in the body frame (None: not grippable).
    """

    name: str
    kind: str
    xyz: tuple[float, float, float]
    half: tuple[float, float]
    height: float
    label: int = 0
    hidden: bool = False
    temperature_c: float | None = None
    emissivity: float = 1.0
    radar_amplitude: float = 0.0
    radar_material: str | None = None
    tones_hz: tuple[float, ...] = ()
    tone_phases: tuple[float, ...] = ()
    sound_amplitude: float = 0.0
    grasp: tuple[float, float, float] | None = None
    joint: str | None = None  # free | hinge | None (static)

    @property
    def disc(self) -> bool:
        return self.kind in ("can", "bottle", "item", "green cylinder", "blue ball")


@dataclass
class Layout:
    task: str
    seed: int
    shift: str | None
    target: int
    instruction: str
    objects: list[SimObject] = field(default_factory=list)

    @property
    def grippable(self) -> list[SimObject]:
        return [o for o in self.objects if o.grasp is not None]

    def by_name(self, name: str) -> SimObject:
        return next(o for o in self.objects if o.name == name)


def instruction(task: str, shift: str | None, target_name: str = "") -> str:
    if task == "thermal":
        return f"pick up the cold {'bottle' if shift == 'drink' else 'can'} and put it in the bin"
    if task == "mmwave":
        return "open the box that has something inside"
    if task == "acoustic":
        return f"pull the {'towel' if shift == 'towel' else 'cloth'} off the ringing phone"
    return f"put the {target_name} in the bin"


class PlacementError(RuntimeError):
    """No placement found; the simulator re-draws with another attempt."""


def _place(
    rng: np.random.Generator, radii: list[float], margin: float, reach=REACH
) -> list[tuple[float, float]]:
    """Non-overlapping centres inside the reach annulus in front of the arm."""

    def sample(g: np.random.Generator) -> tuple[float, float]:
        dist, ang = g.uniform(*reach), g.uniform(-1.1, 1.1)  # metres from the base; radians from +y
        return BASE_XY[0] + dist * np.sin(ang), BASE_XY[1] + dist * np.cos(ang)

    return place_apart(rng, radii, margin, sample, rounds=500, tries=200, error=PlacementError)


def make_layout(
    task: str, seed: int, shift: str | None = None, swap_hidden: bool = False, attempt: int = 0
) -> Layout:
    """The randomised layout of one episode; deterministic in (task, seed, shift, swap_hidden, attempt).

    ``swap_hidden`` changes only which candidate holds the hidden state; ``attempt`` re-draws the placement
    (the simulator does so when the expert's plan is out of reach).
    """
    if task not in TASKS:
        raise ValueError(f"unknown task '{task}'; tasks: {', '.join(TASKS)}")
    if shift is not None and shift not in SHIFTS:
        raise ValueError(f"unknown shift '{shift}'; shifts: {', '.join(SHIFTS)} (or null)")
    rng = np.random.default_rng([int(seed), TASKS.index(task), 7, int(attempt)])
    return _BUILDERS[task](rng, int(seed), shift, swap_hidden)


def _thermal(rng, seed, shift, swap) -> Layout:
    n = int(rng.integers(2, 4))
    kind, radius, half_h = ("bottle", 0.028, 0.07) if shift == "drink" else ("can", 0.033, 0.06)
    pts = _place(rng, [0.045] * n + [0.08], margin=0.02)
    cold = float(rng.uniform(15.5, 18.0))
    warm = rng.uniform(36.0, 42.0, size=n)
    h = choose_hidden(rng, n, swap)
    objs = [SimObject("bin", "bin", (*pts[n], 0.0), (0.065, 0.065), 0.035, radar_amplitude=0.15)]
    for i in range(n):
        objs.append(
            SimObject(
                f"cand{i + 1}",
                kind,
                (*pts[i], half_h),
                (radius, radius),
                2 * half_h,
                label=i + 1,
                temperature_c=cold if i == h else float(warm[i]),
                emissivity=0.95,
                radar_amplitude=0.5,
                grasp=(0.0, 0.0, 0.0),
                joint="free",
            )
        )
    return Layout("thermal", seed, shift, h + 1, instruction("thermal", shift), objs)


BOX_HALF, BOX_HEIGHT = 0.045, 0.07


def _mmwave(rng, seed, shift, swap) -> Layout:
    n = int(rng.integers(2, 4))
    pts = _place(rng, [BOX_HALF * 1.42] * n, margin=0.02, reach=(0.14, 0.19))
    h = choose_hidden(rng, n, swap)
    material = "foam" if shift == "foam" else "cardboard"
    objs = []
    for i, (x, y) in enumerate(pts):
        objs.append(
            SimObject(
                f"box{i + 1}",
                "box",
                (x, y, 0.0),
                (BOX_HALF, BOX_HALF),
                BOX_HEIGHT,
                label=i + 1,
                radar_amplitude=0.03,
                radar_material=material,
            )
        )
        # the lid's body frame is its hinge (the edge nearer the arm); the handle is the far edge
        objs.append(
            SimObject(
                f"cand{i + 1}",
                "lid",
                (x, y - BOX_HALF, BOX_HEIGHT),
                (BOX_HALF, BOX_HALF),
                0.006,
                label=i + 1,
                radar_amplitude=0.02,
                grasp=(0.0, 2 * BOX_HALF - 0.006, 0.006),
                joint="hinge",
            )
        )
    off = rng.uniform(-0.015, 0.015, size=2)
    objs.append(
        SimObject(
            "item",
            "item",
            (pts[h][0] + off[0], pts[h][1] + off[1], 0.02),
            (0.02, 0.02),
            0.035,
            hidden=True,
            radar_amplitude=1.0,
            radar_material="metal",
        )
    )
    return Layout("mmwave", seed, shift, h + 1, instruction("mmwave", shift), objs)


def _acoustic(rng, seed, shift, swap) -> Layout:
    n = int(rng.integers(2, 4))
    half = (0.07, 0.06) if shift == "towel" else (0.06, 0.052)
    pts = _place(rng, [0.85 * float(np.hypot(*half))] * n, margin=0.0, reach=(0.14, 0.19))
    h = choose_hidden(rng, n, swap)
    phases = tuple(float(p) for p in rng.uniform(0, 2 * np.pi, size=len(PHONE_TONES_HZ)))
    off = rng.uniform(-0.01, 0.01, size=2)
    objs = [
        SimObject(
            "phone",
            "phone",
            (pts[h][0] + off[0], pts[h][1] + off[1], 0.002),
            (0.03, 0.06),
            0.004,
            hidden=True,
            radar_amplitude=0.3,
            tones_hz=PHONE_TONES_HZ,
            tone_phases=phases,
            sound_amplitude=1.0,
        )
    ]
    kind = "towel" if shift == "towel" else "cloth"
    for i, (x, y) in enumerate(pts):
        objs.append(
            SimObject(
                f"cand{i + 1}",
                kind,
                (x, y, 0.003),
                half,
                0.006,
                label=i + 1,
                radar_amplitude=0.01,
                radar_material="cloth",
                grasp=(0.0, -half[1] + 0.015, 0.0),
                joint="free",
            )
        )
    return Layout("acoustic", seed, shift, h + 1, instruction("acoustic", shift), objs)


def _pick_place(rng, seed, shift, swap) -> Layout:
    names = list(PICK_OBJECTS)
    n = int(rng.integers(2, 4))
    chosen = [names[i] for i in rng.choice(len(names), size=n, replace=False)]
    pts = _place(rng, [0.035] * n + [0.08], margin=0.02)
    h = int(rng.integers(n))
    objs = [SimObject("bin", "bin", (*pts[n], 0.0), (0.065, 0.065), 0.035, radar_amplitude=0.15)]
    for i, name in enumerate(chosen):
        shape, size, _ = PICK_OBJECTS[name]
        half_h = {"box": size[-1], "cylinder": size[-1], "sphere": size[0], "capsule": size[0]}[shape]
        objs.append(
            SimObject(
                f"cand{i + 1}",
                name,
                (*pts[i], half_h),
                (size[0], size[0]),
                2 * half_h,
                label=i + 1,
                radar_amplitude=0.3,
                grasp=(0.0, 0.0, 0.0),
                joint="free",
            )
        )
    return Layout("pick_place", seed, shift, h + 1, instruction("pick_place", shift, chosen[h]), objs)


_BUILDERS = {"thermal": _thermal, "mmwave": _mmwave, "acoustic": _acoustic, "pick_place": _pick_place}


# ------------------------------------------------------------------------------------------------- MJCF
_LOOK = {
    "can": (0.78, 0.16, 0.14, 1),
    "bottle": (0.2, 0.55, 0.3, 1),
    "bin": (0.88, 0.88, 0.9, 1),
    "cardboard": (0.55, 0.4, 0.25, 1),
    "cardboard_lid": (0.72, 0.56, 0.36, 1),
    "foam": (0.92, 0.92, 0.86, 1),
    "foam_lid": (0.97, 0.97, 0.92, 1),
    "cloth": (0.28, 0.42, 0.65, 1),
    "towel": (0.85, 0.8, 0.65, 1),
    "hidden": (0.3, 0.3, 0.3, 1),
}


def _rgba(key: str) -> str:
    return " ".join(f"{v:.3f}" for v in _LOOK[key])


def _object_xml(o: SimObject, box_material: str) -> str:
    x, y, z = o.xyz
    hidden = 'group="3" contype="0" conaffinity="0"' if o.hidden else 'group="0"'
    if o.kind in ("can", "bottle"):
        r, hh = o.half[0], o.height / 2
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}"><freejoint/>
      <geom type="cylinder" size="{r} {hh}" rgba="{_rgba(o.kind)}" mass="0.12" {hidden}/>
      <geom type="cylinder" size="{r * 0.8} 0.002" pos="0 0 {hh}" rgba=".8 .8 .82 1"
            contype="0" conaffinity="0"/>
    </body>"""
    if o.kind == "bin":
        hx, hz = o.half[0], o.height
        walls = "".join(
            f'<geom type="box" size="{sx} {sy} {hz / 2}" pos="{px} {py} {hz / 2}" rgba="{_rgba("bin")}"/>'
            for sx, sy, px, py in (
                (hx, 0.004, 0, hx),
                (hx, 0.004, 0, -hx),
                (0.004, hx, hx, 0),
                (0.004, hx, -hx, 0),
            )
        )
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}">
      <geom type="box" size="{hx} {hx} 0.003" pos="0 0 0.003" rgba="{_rgba("bin")}"/>{walls}
    </body>"""
    if o.kind == "box":
        h, hz = o.half[0], o.height
        walls = "".join(
            f'<geom type="box" size="{sx} {sy} {hz / 2}" pos="{px} {py} {hz / 2}" '
            f'rgba="{_rgba(box_material)}"/>'
            for sx, sy, px, py in ((h, 0.003, 0, h), (h, 0.003, 0, -h), (0.003, h, h, 0), (0.003, h, -h, 0))
        )
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}">
      <geom type="box" size="{h} {h} 0.002" pos="0 0 0.002" rgba="{_rgba(box_material)}"/>{walls}
    </body>"""
    if o.kind == "lid":
        h = o.half[0]
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}">
      <joint name="{o.name}_hinge" type="hinge" axis="1 0 0" range="0 2.2" damping="0.02"/>
      <geom type="box" size="{h + 0.003} {h + 0.002} 0.003" pos="0 {h} 0.003"
            rgba="{_rgba(box_material + "_lid")}"
            contype="0" conaffinity="0" mass="0.03"/>
      <geom type="box" size="0.015 0.004 0.004" pos="0 {2 * h - 0.004} 0.008" rgba=".85 .8 .65 1"
            contype="0" conaffinity="0" mass="0.002"/>
    </body>"""
    if o.kind == "item":
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}">
      <geom type="cylinder" size="0.02 0.015" rgba="{_rgba("hidden")}" {hidden}/>
    </body>"""
    if o.kind in ("cloth", "towel"):
        hx, hy = o.half
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}"><freejoint/>
      <geom type="box" size="{hx} {hy} 0.003" rgba="{_rgba(o.kind)}" mass="0.05" contype="2" conaffinity="1"
            friction="1.2 0.01 0.001"/>
    </body>"""
    if o.kind == "phone":
        return f"""
    <body name="{o.name}" pos="{x} {y} {z}">
      <geom type="box" size="{o.half[0]} {o.half[1]} 0.002" rgba="{_rgba("hidden")}" {hidden}/>
    </body>"""
    shape, size, rgba = PICK_OBJECTS[o.kind]
    size_s = " ".join(str(s) for s in size)
    euler = ' euler="1.5708 0 0"' if shape == "capsule" else ""
    rgba_s = " ".join(str(v) for v in rgba)
    return f"""
    <body name="{o.name}" pos="{x} {y} {z}"><freejoint/>
      <geom type="{shape}" size="{size_s}" rgba="{rgba_s}" mass="0.05"{euler}/>
    </body>"""


def _xyaxes_looking(pos: np.ndarray, target: np.ndarray) -> str:
    f = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return " ".join(f"{v:.5f}" for v in (*right, *up))


def scene_xml(layout: Layout, thermal_camera: dict | None = None) -> str:
    """The whole MJCF: table, arm, cameras (top, front, wrist, and the thermal camera's mount), objects."""
    box_material = "foam" if layout.shift == "foam" else "cardboard"
    fovy_top = float(np.degrees(2 * np.arctan(0.3 / TOP_CAMERA_HEIGHT)))
    front_pos = np.array([0.0, 0.38, 0.32])
    cams = [
        f'<camera name="top" pos="0 0 {TOP_CAMERA_HEIGHT}" xyaxes="1 0 0 0 1 0" fovy="{fovy_top:.4f}"/>',
        f'<camera name="front" pos="{" ".join(map(str, front_pos))}" '
        f'xyaxes="{_xyaxes_looking(front_pos, np.array([0.0, -0.1, 0.0]))}" fovy="60"/>',
    ]
    if thermal_camera is not None:
        tc = thermal_camera
        yaw = np.deg2rad(tc["yaw_deg"])
        cols, rows = tc["cols"], tc["rows"]
        fovy = np.degrees(2 * np.arctan(np.tan(np.deg2rad(tc["fov_deg"]) / 2) * rows / cols))
        c, s = np.cos(yaw), np.sin(yaw)
        cams.append(
            f'<camera name="thermal" pos="{" ".join(map(str, tc["mount_xyz"]))}" '
            f'xyaxes="{c:.6f} {s:.6f} 0 {-s:.6f} {c:.6f} 0" fovy="{fovy:.5f}"/>'
        )
    objects = "".join(_object_xml(o, box_material) for o in layout.objects)
    table = " ".join(f"{v:.4f}" for v in TABLE_RGBA)
    return f"""<mujoco model="omnivla_{layout.task}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="640"/><quality shadowsize="0"/>
    <headlight ambient=".45 .45 .45" diffuse=".5 .5 .5" specular="0 0 0"/></visual>
  <default>{so101.ARM_DEFAULTS}</default>
  <asset>{so101.ARM_ASSETS}
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".78 .82 .86" rgb2=".5 .55 .6"
      width="16" height="16"/>
  </asset>
  <worldbody>
    <light pos="0 -0.2 1.5" dir="0 0.2 -1" directional="true" castshadow="false" diffuse=".35 .35 .35"/>
    <geom name="table" type="box" size="0.6 0.6 0.02" pos="0 0 -0.02" rgba="{table}"/>
    {"".join(cams)}
    {so101.arm_body(BASE_XY)}
    {objects}
  </worldbody>
  <actuator>
{so101.arm_actuators()}
  </actuator>
</mujoco>"""

"""Scene description and world geometry of the synthetic tabletop.

World frame: the table is the plane z = 0, x points right, y forward (away from the robot), z up. The RGB
camera is a top-down orthographic view of ``WORKSPACE``: image row 0 is the far edge (y max), column 0 the
left edge (x min). Sensors hang above the table looking straight down from their own mounts, offset (and for
the thermal camera rotated) against the RGB camera, so each needs the paper's rotate + crop calibration.

Down-looking arrays (radar, microphones) keep the array x axis along world +x and the array y axis ("up" for
someone looking along the boresight) along world +y; boresight +z of the array is world -z. So positive
azimuth is to the right in the RGB image and positive elevation is towards its top.

The helpers at the bottom derive the calibration dicts of the synthetic rig from the mounts; the sensor
plugins carry the same numbers as their defaults (tests check they agree).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class Workspace:
    """The table rectangle the RGB camera sees, in metres."""

    xmin: float = -0.3
    xmax: float = 0.3
    ymin: float = -0.3
    ymax: float = 0.3

    def world_to_pixel(self, x: np.ndarray | float, y: np.ndarray | float, hw: tuple[int, int]):
        """World (x, y) -> RGB pixel (u, v), pixel centres at integers."""
        h, w = hw
        u = (np.asarray(x) - self.xmin) / (self.xmax - self.xmin) * w - 0.5
        v = (self.ymax - np.asarray(y)) / (self.ymax - self.ymin) * h - 0.5
        return u, v

    def metres_to_pixels(self, d: float, hw: tuple[int, int]) -> float:
        return d / (self.xmax - self.xmin) * hw[1]


WORKSPACE = Workspace()
#: room temperature of both simulators' scenes (°C)
AMBIENT_C = 24.0
#: the ringing phone's tones (Hz), in both simulators
PHONE_TONES_HZ = (2000.0, 2800.0, 3600.0)

Shape = Literal["disc", "rect"]


@dataclass(frozen=True)
class SceneObject:
    """One object with everything every sensor needs; ``rgb=None`` means not visible to the RGB camera.

    ``size`` is (radius, radius) for a disc and the half extents (hx, hy) for an axis-aligned rectangle.
    ``label`` is the 1-based candidate number (0: not a candidate). ``temperature_c=None`` means ambient.
    ``emissivity`` scales what the thermal camera sees (omnivla.sensors.thermal_model).
    """

    name: str
    shape: Shape
    x: float
    y: float
    size: tuple[float, float]
    z_top: float
    rgb: tuple[int, int, int] | None = None
    label: int = 0
    temperature_c: float | None = None
    radar_amplitude: float = 0.0
    emissivity: float = 1.0
    tones_hz: tuple[float, ...] = ()
    sound_amplitude: float = 0.0
    tone_phases: tuple[float, ...] = ()
    #: an occluder for the radar (omnivla.sensors.fmcw.MATERIAL_LOSS_DB key, e.g. "cardboard", "metal")
    radar_material: str | None = None

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Footprint test on the table plane (vectorised)."""
        if self.shape == "disc":
            return (x - self.x) ** 2 + (y - self.y) ** 2 <= self.size[0] ** 2
        return (np.abs(x - self.x) <= self.size[0]) & (np.abs(y - self.y) <= self.size[1])

    def radar_points(self) -> np.ndarray:
        """Point scatterers (N, 3): a rectangle's four top corners and centre, a disc's top centre."""
        if self.shape == "rect":
            hx, hy = 0.8 * self.size[0], 0.8 * self.size[1]
            offs = np.array([[0, 0], [hx, hy], [-hx, hy], [hx, -hy], [-hx, -hy]])
        else:
            offs = np.zeros((1, 2))
        z = np.full((len(offs), 1), self.z_top)
        return np.hstack([offs + [self.x, self.y], z])

    def moved(self, **changes) -> SceneObject:
        return replace(self, **changes)


@dataclass(frozen=True)
class Gripper:
    x: float
    y: float
    z: float
    opening: float  # 1 = open, 0 = closed

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.opening], dtype=np.float32)


@dataclass(frozen=True)
class Scene:
    """A snapshot of the world at one step; sensors' forward models read only this."""

    task: str
    objects: tuple[SceneObject, ...]
    gripper: Gripper
    ambient_c: float = 24.0
    noise_seed: int = 0
    workspace: Workspace = field(default_factory=Workspace)

    def by_height(self) -> list[SceneObject]:
        """Objects bottom to top (later ones cover earlier ones from above); stable for equal heights."""
        return sorted(self.objects, key=lambda o: o.z_top)


# --------------------------------------------------------------------------------------------------------
# Sensor mounts of the synthetic rig (metres, degrees). The plugins' defaults mirror these.
THERMAL_MOUNT = {
    "mount_xyz": (0.03, -0.02, 0.75),
    "mount_yaw_deg": 10.0,
    "fov_deg": 55.0,
    "rows": 24,
    "cols": 32,
}
MMWAVE_MOUNT = {"mount_xyz": (-0.04, -0.03, 0.60)}
ACOUSTIC_MOUNT = {"mount_xyz": (0.04, 0.03, 0.55)}
#: height of the plane the calibration is fitted for (about the objects' top surfaces)
CALIBRATION_PLANE_Z = 0.05


def pinhole_table_points(
    mount_xyz: tuple[float, float, float],
    yaw_deg: float,
    rows: int,
    cols: int,
    fov_deg: float,
    plane_z: float = 0.0,
    supersample: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) on the plane z = plane_z seen by each (sub)pixel of a down-looking pinhole camera.

    The camera's image right is world direction yaw (CCW from +x), image up is yaw + 90°; square pixels,
    ``fov_deg`` across the columns. Returns two (rows*s, cols*s) arrays.
    """
    px, py, pz = mount_xyz
    depth = pz - plane_z
    f = (cols / 2) / np.tan(np.deg2rad(fov_deg) / 2)
    s = supersample
    c = (np.arange(cols * s) + 0.5) / s - 0.5  # sub-pixel centres in pixel coordinates
    r = (np.arange(rows * s) + 0.5) / s - 0.5
    a = (c[None, :] - (cols - 1) / 2) * depth / f  # metres along image right
    b = -(r[:, None] - (rows - 1) / 2) * depth / f  # metres along image up
    yaw = np.deg2rad(yaw_deg)
    wx = px + a * np.cos(yaw) - b * np.sin(yaw)
    wy = py + a * np.sin(yaw) + b * np.cos(yaw)
    return wx, wy


def pinhole_calibration(
    mount_xyz: tuple[float, float, float],
    mount_yaw_deg: float,
    rows: int,
    cols: int,
    fov_deg: float,
    plane_z: float = 0.0,
    workspace: Workspace = WORKSPACE,
) -> dict:
    """Exact rotate + crop for a down-looking pinhole camera (a plane parallel to the sensor is a similarity).

    Rotating the sensor image by +yaw (CCW as displayed) makes it axis-aligned with the RGB view; the rotated
    pixel of world (x, y) is then (cx + k (x - px), cy - k (y - py)) with k = f / depth.
    """
    px, py, pz = mount_xyz
    k = (cols / 2) / np.tan(np.deg2rad(fov_deg) / 2) / (pz - plane_z)
    cx, cy = (cols - 1) / 2, (rows - 1) / 2

    def fx(x: float) -> float:
        return (cx + k * (x - px) + 0.5) / cols

    def fy(y: float) -> float:
        return (cy - k * (y - py) + 0.5) / rows

    crop = [fx(workspace.xmin), fy(workspace.ymax), fx(workspace.xmax), fy(workspace.ymin)]
    return {"rotation_deg": float(mount_yaw_deg), "crop": [round(float(v), 4) for v in crop]}


def world_to_array(points: np.ndarray, mount_xyz: tuple[float, float, float]) -> np.ndarray:
    """World points (N, 3) -> a down-looking array's frame (x, y in the array plane, z along boresight)."""
    m = np.asarray(mount_xyz, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0] - m[0], p[..., 1] - m[1], m[2] - p[..., 2]], axis=-1)


def world_to_angles(
    points: np.ndarray, mount_xyz: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation (degrees, eq. 1 convention) of world points seen from a down-looking array."""
    a = world_to_array(points, mount_xyz)
    az = np.degrees(np.arctan2(a[..., 0], a[..., 2]))
    el = np.degrees(np.arctan2(a[..., 1], np.hypot(a[..., 0], a[..., 2])))
    return az, el


def angular_calibration(
    mount_xyz: tuple[float, float, float],
    az_range_deg: tuple[float, float],
    n_az: int,
    el_range_deg: tuple[float, float],
    n_el: int,
    plane_z: float = CALIBRATION_PLANE_Z,
    workspace: Workspace = WORKSPACE,
) -> dict:
    """Least-squares crop of an az/el map (displayed with elevation up) onto the workspace at ``plane_z``.

    Azimuth and elevation are not linear in table position (atan), so a crop is an approximation; fitting it
    over the whole workspace keeps the error well under one grid cell for the synthetic rig.
    """
    xs = np.linspace(workspace.xmin, workspace.xmax, 41)
    ys = np.linspace(workspace.ymin, workspace.ymax, 41)
    gx, gy = np.meshgrid(xs, ys)
    az, el = world_to_angles(np.stack([gx, gy, np.full_like(gx, plane_z)], axis=-1), mount_xyz)
    daz = (az_range_deg[1] - az_range_deg[0]) / (n_az - 1)
    delv = (el_range_deg[1] - el_range_deg[0]) / (n_el - 1)
    col = (az - az_range_deg[0]) / daz
    row = (el_range_deg[1] - el) / delv  # row 0 = highest elevation once the map is flipped for display
    ax, bx = np.polyfit(gx.ravel(), col.ravel(), 1)
    ay, by = np.polyfit(gy.ravel(), row.ravel(), 1)
    crop = [
        (ax * workspace.xmin + bx + 0.5) / n_az,
        (ay * workspace.ymax + by + 0.5) / n_el,
        (ax * workspace.xmax + bx + 0.5) / n_az,
        (ay * workspace.ymin + by + 0.5) / n_el,
    ]
    return {"rotation_deg": 0.0, "crop": [round(float(v), 4) for v in crop]}


def place_apart(
    rng: np.random.Generator,
    radii: list[float],
    margin: float,
    sample: Callable[[np.random.Generator], tuple[float, float]],
    rounds: int = 200,
    tries: int = 100,
    error: type[Exception] = RuntimeError,
) -> list[tuple[float, float]]:
    """Centres from ``sample(rng)``, pairwise at least r_i + r_j + margin apart (rejection sampling,
    deterministic for a given rng); ``error`` when ``rounds`` attempts of ``tries`` draws per object fail."""
    for _ in range(rounds):
        pts: list[tuple[float, float]] = []
        for r in radii:
            for _ in range(tries):
                p = sample(rng)
                if all(
                    np.hypot(p[0] - q[0], p[1] - q[1]) >= r + rq + margin
                    for q, rq in zip(pts, radii, strict=False)
                ):
                    pts.append(p)
                    break
            else:
                break
        if len(pts) == len(radii):
            return pts
    raise error(f"could not place {len(radii)} objects without overlap")


def choose_hidden(rng: np.random.Generator, n: int, swap: bool) -> int:
    """Which of ``n`` candidates holds the hidden state; ``swap`` moves it to the next one (same draws)."""
    h = int(rng.integers(n))
    return (h + 1) % n if swap else h


def step_noise_seed(seed: int, t: int, task_index: int) -> int:
    """The sensors' noise seed at step ``t`` of an episode (``Scene.noise_seed``)."""
    return int(np.random.SeedSequence([seed, t, task_index]).generate_state(1)[0])

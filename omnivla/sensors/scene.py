"""The scene contract: what a sensor's forward model (``SensorPlugin.simulate(scene)``) receives.

Both simulators (the synthetic tabletop, ``omnivla.sim.tabletop``, and the MuJoCo SO-101 benchmark,
``omnivla.sim.mujoco``) produce a :class:`Scene` at every step; a sensor plugin reads only this module, never
the simulators. A sensor that needs the simulator to render something for it declares it as a capability in
``SensorPlugin.renders`` (e.g. :data:`TEMPERATURE_RENDER`: a per-pixel temperature image through its pinhole
camera, which the MuJoCo simulator renders by segmentation) instead of being recognised by its attributes.

World frame: the table is the plane z = 0, x points right, y forward (away from the robot), z up. The RGB
camera is a top-down orthographic view of ``WORKSPACE``: image row 0 is the far edge (y max), column 0 the
left edge (x min). Sensors hang above the table looking straight down from their own mounts, offset (and for
the thermal camera rotated) against the RGB camera, so each needs the paper's rotate + crop calibration.

Down-looking arrays (radar, microphones) keep the array x axis along world +x and the array y axis ("up" for
someone looking along the boresight) along world +y; boresight +z of the array is world -z. So positive
azimuth is to the right in the RGB image and positive elevation is towards its top.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal, Protocol, runtime_checkable

import numpy as np

#: capability: the simulator renders a temperature image (°C) through the sensor's pinhole camera and the
#: sensor turns it into its native frame (:class:`TemperatureCamera`)
TEMPERATURE_RENDER = "temperature_render"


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


@dataclass(frozen=True)
class PinholeCamera:
    """A down-looking pinhole camera: mount (metres), yaw (degrees CCW from +x), horizontal FOV, raster."""

    mount_xyz: tuple[float, float, float]
    yaw_deg: float
    fov_deg: float
    rows: int
    cols: int


@runtime_checkable
class TemperatureCamera(Protocol):
    """What a sensor with the :data:`TEMPERATURE_RENDER` capability gives the simulator."""

    blur_sigma_px: float
    noise_c: float

    def pinhole(self) -> PinholeCamera: ...

    def native_from_celsius(self, celsius: np.ndarray) -> np.ndarray: ...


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

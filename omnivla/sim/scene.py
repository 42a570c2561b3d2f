"""The simulators' shared world: the synthetic rig's sensor mounts and their calibrations, placement and
hidden-state draws, noise seeds. The scene contract itself (``Scene``, ``SceneObject``, ``Gripper``,
``Workspace`` and the geometry helpers) lives in :mod:`omnivla.sensors.scene`, below the simulators.

The helpers derive the calibration dicts of the synthetic rig from the mounts; the sensor plugins carry the
same numbers as their defaults (tests check they agree).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from omnivla.sensors.scene import WORKSPACE, Workspace, world_to_angles

#: room temperature of both simulators' scenes (°C)
AMBIENT_C = 24.0
#: the ringing phone's tones (Hz), in both simulators
PHONE_TONES_HZ = (2000.0, 2800.0, 3600.0)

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

"""Scripted experts with privileged knowledge (they know the target): Cartesian waypoints -> IK -> joints.

A plan is a list of keyframes (tcp position, gripper opening, duration weight); each is solved by damped
least-squares IK seeded with the previous solution, and the joint keyframes are interpolated linearly over the
episode, the same way the lightweight tabletop's expert interpolates its gripper keyframes.
"""

from __future__ import annotations

import numpy as np

from omnivla.sim.mujoco import so101
from omnivla.sim.mujoco.ik import InverseKinematics
from omnivla.sim.mujoco.scenes import BASE_XY, Layout

#: IK position error (m) above which a plan counts as out of reach
REACH_TOLERANCE = 0.004
Keyframe = tuple[tuple[float, float, float], float, float]  # (tcp xyz, opening, weight of the segment to it)


class OutOfReach(RuntimeError):
    pass


def keyframes(layout: Layout) -> list[Keyframe]:
    """The task's waypoints for the target candidate (home pose excluded)."""
    target = next(o for o in layout.grippable if o.label == layout.target)
    x, y, z = target.xyz
    if layout.task in ("thermal", "pick_place"):
        bin_ = layout.by_name("bin")
        bx, by, _ = bin_.xyz
        place_z = target.height / 2 + 0.045
        carry_z = target.height / 2 + 0.08  # the object's bottom 8 cm up: clear of the bin's walls
        return [
            ((x, y, carry_z), 1.0, 5),
            ((x, y, z), 1.0, 2),
            ((x, y, z), 0.0, 1.5),
            ((x, y, carry_z), 0.0, 1.5),
            ((bx, by, carry_z), 0.0, 3),
            ((bx, by, place_z), 0.0, 1.5),
            ((bx, by, place_z), 1.0, 1.2),
            ((bx, by, carry_z), 1.0, 1.3),
        ]
    if layout.task == "mmwave":
        hx, hy, hz = target.xyz  # hinge
        length, dz = target.grasp[1], target.grasp[2]
        arc = [
            ((hx, hy + length * np.cos(a), hz + dz + length * np.sin(a)), 0.0, w)
            for a, w in ((0.45, 1.2), (0.9, 1.2), (1.3, 1.2), (1.3, 1.0))
        ]
        handle = (hx, hy + length, hz + dz)
        return [
            ((handle[0], handle[1], handle[2] + 0.08), 1.0, 5),
            (handle, 1.0, 2),
            (handle, 0.0, 1.5),
            *arc,
        ]
    # acoustic: grasp the near edge, drag sideways (away from the centre line), let go
    gx, gy = x + target.grasp[0], y + target.grasp[1]
    radial = np.array([gx - BASE_XY[0], gy - BASE_XY[1]])
    tangent = np.array([radial[1], -radial[0]]) / np.linalg.norm(radial)
    if tangent[0] * np.sign(gx if abs(gx) > 1e-6 else 1.0) < 0:
        tangent = -tangent
    ex, ey = np.array([gx, gy]) + 0.15 * tangent
    grasp_z = 0.008
    return [
        ((gx, gy, 0.1), 1.0, 5),
        ((gx, gy, grasp_z), 1.0, 2),
        ((gx, gy, grasp_z), 0.0, 1.5),
        ((ex, ey, 0.03), 0.0, 3),
        ((ex, ey, 0.03), 1.0, 1),
        ((ex, ey, 0.1), 1.0, 1),
    ]


def plan(layout: Layout, ik: InverseKinematics, length: int) -> np.ndarray:
    """(length, 6) joint commands (degrees, gripper percent) from the home pose through the keyframes."""
    keys = keyframes(layout)
    joints = [so101.HOME_RAD]
    openings = [1.0]
    q = np.array([np.arctan2(-(keys[0][0][0] - BASE_XY[0]), keys[0][0][1] - BASE_XY[1]), 0.5, 1.4, 1.2, 0.0])
    for pos, opening, _ in keys:
        q, err = ik.solve(np.asarray(pos), q)
        if err > REACH_TOLERANCE:
            raise OutOfReach(
                f"{layout.task} seed {layout.seed}: keyframe {pos} is {err * 1000:.1f} mm out of reach"
            )
        joints.append(q)
        openings.append(opening)
    weights = np.array([w for _, _, w in keys], dtype=np.float64)
    bounds = np.rint(np.concatenate([[0], np.cumsum(weights)]) / weights.sum() * (length - 1))
    t = np.arange(length)
    arm = np.stack([np.interp(t, bounds, np.asarray(joints)[:, j]) for j in range(5)], axis=1)
    grip = np.interp(t, bounds, openings)
    return np.stack([so101.to_action(a, g) for a, g in zip(arm, grip, strict=True)])

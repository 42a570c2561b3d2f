"""Damped least-squares inverse kinematics on any MuJoCo model: a site's pose from named joints.

Works on a private MjData (kinematics only, no physics), so it can plan while the episode runs. Used by the
scripted experts; it is model-agnostic, so a user's own SO-101 MJCF with a ``tcp`` site plans the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


class InverseKinematics:
    def __init__(self, model: mujoco.MjModel, site: str, joints: Sequence[str]) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(site).id
        ids = [model.joint(j).id for j in joints]
        self.qpos_idx = np.array([model.jnt_qposadr[i] for i in ids])
        self.dof_idx = np.array([model.jnt_dofadr[i] for i in ids])
        self.low = model.jnt_range[ids, 0].copy()
        self.high = model.jnt_range[ids, 1].copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position and rotation matrix for joint values ``q``."""
        self.data.qpos[self.qpos_idx] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(
        self,
        position: np.ndarray,
        q0: np.ndarray,
        axis: np.ndarray = (0.0, 0.0, -1.0),
        iterations: int = 300,
        damping: float = 1e-4,
        axis_weight: float = 0.2,
        tol: float = 1e-4,
    ) -> tuple[np.ndarray, float]:
        """Joints putting the site at ``position`` with its z axis along ``axis`` (default: pointing down).

        Rotation about the site's own z axis is left free (it stays near ``q0``), so a 5-joint arm has an
        exact solution wherever the point is reachable. Returns (joints, position error in metres).
        """
        q = np.clip(np.asarray(q0, dtype=np.float64).copy(), self.low, self.high)
        target_axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
        err_pos = np.inf
        for _ in range(iterations):
            pos, mat = self.forward(q)
            err_p = np.asarray(position, dtype=np.float64) - pos
            err_r = np.cross(mat[:, 2], target_axis)  # angular velocity turning the site's z onto the axis
            err_pos = float(np.linalg.norm(err_p))
            if err_pos < tol and np.linalg.norm(err_r) < 10 * tol:
                break
            mujoco.mj_comPos(self.model, self.data)
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
            jac = np.vstack([self._jacp[:, self.dof_idx], axis_weight * self._jacr[:, self.dof_idx]])
            err = np.concatenate([err_p, axis_weight * err_r])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), err)
            q = np.clip(q + dq, self.low, self.high)
        return q, err_pos

"""A simplified SO-101 arm for MuJoCo, written for OmniVLA from primitives (no meshes; Apache-2.0).

Link lengths follow TheRobotStudio's SO-101 (SO-ARM100 repository, Apache-2.0): shoulder-lift axis 11.6 cm
above the base, upper arm 11.6 cm, forearm 13.5 cm, wrist-flex axis to the jaw tips 9.8 cm, joint limits of
its STS3215 servos. Differences, on purpose: capsules and boxes instead of the CAD meshes (fast software
rendering); joint zero is the arm straight up and every pitch joint bends forward for positive angles (a clean
convention for IK, not the real robot's calibration); the jaw is a parallel slide (0-4 cm) instead of a hinge.
The arm's geoms do not collide with the scene: grasps are kinematic attachments (see ``env.py``).

Actions and states are LeRobot SO-101 style: five arm joints in degrees, then the gripper in percent open
(0 closed .. 100 open).
"""

from __future__ import annotations

import numpy as np

ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
GRIPPER_JOINT = "gripper"
JOINT_NAMES = (*ARM_JOINTS, GRIPPER_JOINT)
#: dataset feature names, as lerobot's so101_follower writes them
FEATURE_NAMES = [f"{n}.pos" for n in JOINT_NAMES]
#: joint ranges (rad) of this model; the gripper slide in metres
ARM_RANGES = {
    "shoulder_pan": (-1.92, 1.92),
    "shoulder_lift": (-1.75, 1.75),
    "elbow_flex": (-0.2, 2.9),
    "wrist_flex": (-1.8, 2.2),
    "wrist_roll": (-2.74, 2.84),
}
GRIPPER_TRAVEL_M = 0.04
SHOULDER_HEIGHT = 0.116
UPPER_ARM, FOREARM, WRIST_TO_TCP = 0.116, 0.135, 0.098
#: the arm's rest pose (rad): folded above the base, gripper open
HOME_RAD = np.array([0.0, -0.35, 2.3, 1.2, 0.0])

ARM_DEFAULTS = """
    <default class="arm">
      <geom contype="0" conaffinity="0" group="1"/>
      <joint damping="1.5" armature="0.01" frictionloss="0.02"/>
      <position kp="120" kv="4" forcerange="-12 12"/>
    </default>
"""

ARM_ASSETS = """
    <material name="so101_yellow" rgba="1 0.82 0.12 1" specular="0.2"/>
    <material name="so101_black" rgba="0.12 0.12 0.12 1" specular="0.3"/>
"""


def arm_body(base_xy: tuple[float, float]) -> str:
    """MJCF of the arm, base on the table at ``base_xy`` facing +y; site ``tcp`` between the jaw tips."""
    r = ARM_RANGES
    return f"""
    <body name="base" pos="{base_xy[0]} {base_xy[1]} 0" childclass="arm">
      <geom type="box" size=".045 .04 .025" pos="0 -.01 .025" material="so101_yellow"/>
      <body name="shoulder" pos="0 0 .05">
        <joint name="shoulder_pan" axis="0 0 1" range="{r["shoulder_pan"][0]} {r["shoulder_pan"][1]}"/>
        <geom type="cylinder" size=".032 .022" pos="0 0 .022" material="so101_black"/>
        <geom type="box" size=".03 .02 .025" pos="0 0 .05" material="so101_yellow"/>
        <body name="upper_arm" pos="0 0 {SHOULDER_HEIGHT - 0.05}">
          <joint name="shoulder_lift" axis="-1 0 0" range="{r["shoulder_lift"][0]} {r["shoulder_lift"][1]}"/>
          <inertial pos="0 0 .058" mass="0.1" diaginertia="1.2e-4 1.2e-4 2e-5"/>
          <geom type="capsule" fromto="0 0 0 0 0 {UPPER_ARM}" size=".019" material="so101_yellow"/>
          <body name="lower_arm" pos="0 0 {UPPER_ARM}">
            <joint name="elbow_flex" axis="-1 0 0" range="{r["elbow_flex"][0]} {r["elbow_flex"][1]}"/>
            <inertial pos="0 0 .067" mass="0.1" diaginertia="1.5e-4 1.5e-4 2e-5"/>
            <geom type="box" size=".022 .022 .02" material="so101_black"/>
            <geom type="capsule" fromto="0 0 0 0 0 {FOREARM}" size=".016" material="so101_yellow"/>
            <body name="wrist" pos="0 0 {FOREARM}">
              <joint name="wrist_flex" axis="-1 0 0" range="{r["wrist_flex"][0]} {r["wrist_flex"][1]}"/>
              <inertial pos="0 0 .02" mass="0.08" diaginertia="3e-5 3e-5 2e-5"/>
              <geom type="box" size=".021 .021 .02" pos="0 0 .018" material="so101_black"/>
              <body name="gripper" pos="0 0 .04">
                <joint name="wrist_roll" axis="0 0 1" range="{r["wrist_roll"][0]} {r["wrist_roll"][1]}"/>
                <inertial pos="0 0 .02" mass="0.08" diaginertia="3e-5 3e-5 2e-5"/>
                <geom type="box" size=".03 .016 .01" pos="0 0 .01" material="so101_yellow"/>
                <geom name="fixed_jaw" type="box" size=".005 .012 .024" pos="-.008 0 .034"
                      material="so101_yellow"/>
                <site name="tcp" pos="0 0 {WRIST_TO_TCP - 0.04}" size=".005" group="4"/>
                <camera name="wrist" pos="0 -.06 -.01" xyaxes="-1 0 0 0 .5 -.866" fovy="80"/>
                <body name="moving_jaw" pos="0 0 0">
                  <joint name="gripper" type="slide" axis="1 0 0" range="0 {GRIPPER_TRAVEL_M}"/>
                  <inertial pos=".01 0 .034" mass="0.012" diaginertia="2e-6 2e-6 2e-6"/>
                  <geom name="moving_jaw" type="box" size=".005 .012 .024" pos=".008 0 .034"
                        material="so101_yellow"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
"""


def arm_actuators() -> str:
    lines = [
        f'    <position class="arm" name="{j}" joint="{j}" ctrlrange="{lo} {hi}"/>'
        for j, (lo, hi) in ARM_RANGES.items()
    ]
    lines.append(
        f'    <position class="arm" name="gripper" joint="gripper" ctrlrange="0 {GRIPPER_TRAVEL_M}" '
        'kp="200"/>'
    )
    return "\n".join(lines)


def to_action(arm_rad: np.ndarray, opening: float) -> np.ndarray:
    """(5 arm angles in rad, opening in [0, 1]) -> the 6-vector in degrees / percent."""
    return np.concatenate([np.degrees(arm_rad), [100.0 * opening]]).astype(np.float32)


def from_action(action: np.ndarray) -> tuple[np.ndarray, float]:
    """Inverse of :func:`to_action`: (arm rad, opening in [0, 1])."""
    a = np.asarray(action, dtype=np.float64)
    return np.radians(a[:5]), float(a[5]) / 100.0


def action_bounds() -> tuple[np.ndarray, np.ndarray]:
    lo = [np.degrees(ARM_RANGES[j][0]) for j in ARM_JOINTS] + [0.0]
    hi = [np.degrees(ARM_RANGES[j][1]) for j in ARM_JOINTS] + [100.0]
    return np.asarray(lo, np.float32), np.asarray(hi, np.float32)

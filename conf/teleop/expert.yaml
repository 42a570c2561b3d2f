# The MuJoCo benchmark's scripted IK expert as a leader arm (robot=mujoco only).
type: omnivla_expert

# The simulated robot's own sensors (robot=mujoco), streamed like a driver's frames.
thermal: {type: sim}
mmwave: {type: sim}
acoustic: {type: sim}

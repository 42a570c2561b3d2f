# The MuJoCo SO-101 benchmark behind lerobot's Robot interface (omnivla.hardware.sim_robot): no hardware.
# Its sensors are the run's (sensor=); drivers=sim streams them at sensor_hz.
type: omnivla_mujoco_so101
task: thermal          # thermal | mmwave | acoustic | pick_place
seed: 0                # the first episode's placement; each next episode draws the next seed
image_size: [96, 96]
sim_cameras: [top]
fps: null              # simulated time per command; null: the control rate (dataset.fps, rate_hz)
episode_length: 60     # the scripted expert's plan (commands)
sensor_hz: {thermal: 8.7}   # a Lepton's rate; sensors not named publish every control period

# The MuJoCo SO-101 benchmark (omnivla.sim.mujoco): scripted IK experts recorded once as a LeRobotDataset v3
# into `dir` and reused after (keyed by a hash of these settings), like the synthetic tabletop.
kind: mujoco
dir: data
tasks: ${oc.dict.keys:sensor}        # the run's sensors name its tasks; also pick_place (everyday objects)
sensors: []                          # sensors recorded besides the run's own (as data=synthetic)
episodes_per_task: 4
episode_length: 60
image_size: [96, 96]
cameras: [top]                       # any of top, front, wrist; the first is the one sensors calibrate to
shift: null                          # the paper's generalisation shifts: drink | foam | towel
fps: 10
seed: 0
rgb_key: observation.images.top
val_fraction: 0.2
sensor_params: {}                    # rig settings on top of the configured sensors' (as data=synthetic)

# The embedded synthetic multi-sensor tabletop, generated on first use into `dir` and reused after.
kind: synthetic
dir: data
# the run's sensors name its tasks (sensor=thermal trains on the thermal task; sensor=all on all three)
tasks: ${oc.dict.keys:sensor}
sensors: [thermal, mmwave, acoustic]
episodes_per_task: 100   # the paper's number of demonstrations per task
episode_length: 30
image_size: [64, 64]
fps: 10
seed: 0
rgb_key: observation.images.top
val_fraction: 0.2
# The data is simulated with each sensor plugin's default rig; override rig parameters here, e.g.
# sensor_params: {thermal: {noise_c: 0.2}}. The sensor/ group configures preprocessing, not simulation.
sensor_params: {}

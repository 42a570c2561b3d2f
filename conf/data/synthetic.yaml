# The embedded synthetic multi-sensor tabletop, generated on first use into `dir` and reused after.
kind: synthetic
dir: data
# the run's sensors name its tasks (sensor=thermal trains on the thermal task; sensor=all on all three)
tasks: ${oc.dict.keys:sensor}
# sensors simulated besides the run's own (always recorded), e.g. [thermal, mmwave, acoustic] for one dataset
# that every sensor's policy can train on; none by default: a thermal run records no radar cube (98 KB a frame)
sensors: []
episodes_per_task: 100   # the paper's number of demonstrations per task
episode_length: 30
image_size: [64, 64]
fps: 10
seed: 0
# candidates per scene: null is the benchmark (2 or 3 identical ones, the hidden state tells which); 1 is a
# diagnostic where RGB alone says where to go (docs/RESULTS.md, "With one can per scene"); train.py's `eval`
# evaluates the same count
candidates: null
rgb_key: observation.images.top
val_fraction: 0.2
# The data is simulated for `sensors` and every configured sensor, with the configured rigs (board, camera
# model, array geometry: the sensor group's keys, less colormap and calibration) and these on top, e.g.
# sensor_params: {thermal: {noise_c: 0.2}}. The dataset is keyed by the rigs and the simulation code.
sensor_params: {}

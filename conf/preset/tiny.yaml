# @package _global_
# A policy that learns a tabletop task on a laptop CPU: the tiny random backbone (trainable encoder, sin-cos
# position code, SmolVLA's last-layer key/values trained, learning rate 4e-3 after a 100-step warm-up), 1500
# steps of batch 32 (Pi0: 64), planar shift augmentation, x/y state dropout (README, "Learning at CPU scale").
# Tests use preset=smoke; tests/test_learning.py trains this preset for 1200 of its 1500 steps.
data:
  # all 100 demonstrations train, as in the paper (closed-loop evaluation at new placements is the measure);
  # on the earlier recipe (3000 steps at 1e-3, 6-pixel shift), 80 (val_fraction 0.2) gave 60% where 100 gave 76%
  val_fraction: 0.0
train:
  # planar shift augmentation (README, "Learning at CPU scale"): each training image moved by up to 10 pixels,
  # the state's and action's x/y by as much on the table, so 100 placements become as many as there are
  # batches; off where the data has no planar frame (MuJoCo's joint space, a recorded dataset), with a warning
  planar_shift_px: 10
  # hide where the arm is (the tabletop state's x/y; MuJoCo's and a recorded SO-101's arm joints) from half the
  # training samples, so the images must say where to go; the jaw stays visible (grasped or not), and on the
  # tabletop the height. Hiding the whole state left the policy unsure whether it held the can: it let go at
  # the next re-plan (training seeds 1 and 3: 82% and 62% of 50 trials; x/y only: 98% and 96%)
  state_dropout: 0.5
  state_dropout_dims: position   # all | position (what the data source declares; all otherwise) | [i, ...]
  # draw each episode's first frame (its home pose) this many times as often as any other frame, 1 = all
  # alike (lerobot's shuffle): docs/RESULTS.md, "VLA-RGB: what was tried", measures what 30 does
  start_frame_weight: 1.0
  start_frames: 1
  max_steps: 1500
  # the backbone's CPU-scale batch (conf/backbone/*.yaml: SmolVLA 32, Pi0 64); train.batch_size=N overrides it
  batch_size: ${oc.select:backbone.tiny_batch_size,32}
  num_workers: 0
  # decode the columns read into memory once when they fit (frames.ChunkedFrames) and keep the sensor images
  # rendered from them (up to as many MiB again); 0 reads from Arrow and renders every time
  memory_mb: 4096
  log_every_n_steps: 20
  checkpoint_every_n_steps: 500
  val_check_interval: 500

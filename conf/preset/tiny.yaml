# @package _global_
# A policy that learns a tabletop task on a laptop CPU: the tiny random backbone (trainable encoder, sin-cos
# position code), 3000 steps of batch 32, state dropout (README, "Learning at CPU scale"). Tests use
# preset=smoke.
train:
  # hide the state from half the training samples, so the images must say where to go
  state_dropout: 0.5
  max_steps: 3000
  batch_size: 32
  num_workers: 0
  # decode the columns read into memory once when they fit (frames.ChunkedFrames); 0 reads from Arrow
  memory_mb: 4096
  log_every_n_steps: 20
  checkpoint_every_n_steps: 500
  val_check_interval: 500

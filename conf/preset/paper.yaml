# @package _global_
# The paper's schedule: pretrained weights, 50K steps, batch 32, bf16 on GPU.
defaults:
  - override /trainer: gpu
backbone:
  pretrained: ${backbone.hub_id}
  tiny: null
train:
  # no planar shift augmentation (the paper trains on its demonstrations as recorded)
  planar_shift_px: 0
  state_dropout: 0.0
  state_dropout_dims: all
  start_frame_weight: 1.0
  start_frames: 1
  max_steps: 50000
  batch_size: 32
  num_workers: 8
  # the loader workers decode frames from Arrow (a paper-scale dataset need not fit in memory)
  memory_mb: 0
  log_every_n_steps: 50
  checkpoint_every_n_steps: 5000
  val_check_interval: 5000

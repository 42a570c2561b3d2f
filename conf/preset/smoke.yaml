# @package _global_
# Seconds, not minutes: what the tests compose. The smallest tiny backbone (16-pixel patches, one vision layer
# of width 32) and a short schedule; it runs every code path but learns no task (preset=tiny does).
backbone:
  tiny:
    patch_size: 16
    vision_hidden: 32
    vision_layers: 1
train:
  state_dropout: 0.0
  max_steps: 300
  batch_size: 8
  num_workers: 0
  # decode the columns read into memory once when they fit (frames.ChunkedFrames); 0 reads from Arrow
  memory_mb: 4096
  log_every_n_steps: 5
  checkpoint_every_n_steps: 30
  val_check_interval: 30

# @package _global_
# Seconds, not minutes: what the tests compose. The smallest tiny backbone (64x64 images through 16-pixel
# patches, one vision layer of width 32) and a short schedule; it runs every code path but learns no task
# (preset=tiny does).
backbone:
  tiny:
    image_size: 64
    patch_size: 16
    vision_hidden: 32
    vision_layers: 1
train:
  planar_shift_px: 0
  state_dropout: 0.0
  state_dropout_dims: all
  start_frame_weight: 1.0
  start_frames: 1
  max_steps: 300
  batch_size: 8
  num_workers: 0
  # decode the columns read into memory once when they fit (frames.ChunkedFrames) and keep the sensor images
  # rendered from them (up to as many MiB again); 0 reads from Arrow and renders every time
  memory_mb: 4096
  log_every_n_steps: 5
  checkpoint_every_n_steps: 30
  val_check_interval: 30

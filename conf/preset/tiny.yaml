# @package _global_
# Minutes on a laptop CPU: the tiny random backbone on the synthetic tabletop (tests use preset=smoke).
train:
  # hide the state from half the training samples, so the images must say where to go (README, Learning)
  state_dropout: 0.5
  max_steps: 300
  batch_size: 8
  num_workers: 0
  log_every_n_steps: 5
  checkpoint_every_n_steps: 30
  val_check_interval: 30

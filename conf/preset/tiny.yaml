# @package _global_
# Minutes on a laptop CPU: the tiny random backbone on the synthetic tabletop.
train:
  max_steps: 300
  batch_size: 8
  num_workers: 0
  log_every_n_steps: 5
  checkpoint_every_n_steps: 30
  val_check_interval: 30

# Lightning callbacks of a training run, each instantiated from its `_target_` (lightning-hydra-template
# style). Add one: '+callbacks.early_stop={_target_: lightning.pytorch.callbacks.EarlyStopping, ...}';
# remove one: '~callbacks.preview'; keep every checkpoint: callbacks.checkpoint.save_top_k=-1.
checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${hydra:runtime.output_dir}/checkpoints
  save_last: true          # last.ckpt: resume with ckpt_path=<run>/checkpoints/last.ckpt
  every_n_train_steps: ${train.checkpoint_every_n_steps}
  save_top_k: 1
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
export_policy:             # <run>/policy: the lerobot policy folder (also written on Ctrl-C)
  _target_: omnivla.training.callbacks.ExportPolicy
  folder: ${hydra:runtime.output_dir}/policy
preview:                   # preview.png: the images the policy sees, at the start of training
  _target_: omnivla.training.callbacks.PreviewImages
  path: ${hydra:runtime.output_dir}/preview.png
plot:                      # loss.png: the loss curves, from the CSV log
  _target_: omnivla.training.callbacks.PlotMetrics
  csv_path: ${hydra:runtime.output_dir}/csv/metrics.csv
  path: ${hydra:runtime.output_dir}/loss.png

# Main config of `python train.py`. Each group below is one folder of conf/; override with group=option.
defaults:
  - sensor: thermal
  - representation: masked
  - segmenter: oracle
  - prompter: static
  - backbone: smolvla
  - data: synthetic
  - trainer: cpu
  - callbacks: default
  - logger: default
  - preset: tiny
  - _self_
  # after _self_, so an experiment can set this file's keys too (eval, init_from, run_name, seed)
  - experiment: null
  # a hyperparameter search (conf/hparams_search/, Optuna), e.g. hparams_search=tabletop_optuna
  - hparams_search: null
  - override hydra/job_logging: default

seed: 0
# Resume a run: ckpt_path=outputs/.../checkpoints/last.ckpt
ckpt_path: null
# Closed-loop evaluation after training, into <run>/eval/ (summary.json): null (none, the default) or a dict
# of conf/evaluate.yaml keys, e.g. eval='{task: auto, trials: 25}'. task: auto (the default here) = the run's
# sensors; the checkpoint is the run's own policy. conf/experiment/ sets it for the paper's protocols.
eval: null
# Start from the weights of an exported policy folder (<run>/policy), e.g. Table III's pretrained OmniVLA.
# The architecture is this run's (backbone, sensors, preset) and must match the folder's tensor by tensor.
init_from: null
# The metric train.py returns to a sweeper that optimises (hparams_search): a key of the run's metrics.json,
# e.g. eval/thermal/success_rate when `eval` is set; null: train/loss.
optimized_metric: null
# Share the run on the Hugging Face hub when training ends (checked before training starts): hub.push=true
# hub.repo_id=you/omnivla-thermal uploads the policy folder; hub.dataset_repo_id=you/name also uploads the
# dataset it trained on. private: a new repo is private unless false.
hub:
  push: false
  repo_id: null
  private: true
  dataset_repo_id: null
run_name: ${hydra:runtime.choices.backbone}-${omnivla.sensors:${hydra:runtime.choices.sensor},${oc.dict.keys:sensor}}-${hydra:runtime.choices.representation}

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${run_name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra:job.num}_${run_name}
  job:
    chdir: false

# @package _global_
# Learning rate and training steps on the embedded benchmark, searched by Optuna's TPE sampler
# (hydra-optuna-sweeper: pip install -e ".[optuna]"), as lightning-hydra-template's hparams_search:
#   python train.py -m hparams_search=tabletop_optuna
# Each trial trains, then evaluates in closed loop; the study maximises `optimized_metric`, the closed-loop
# success rate of the run's task (train.py returns it to the sweeper). Trials are ordinary run folders of the
# sweep folder, so the report reads them as any sweep's.
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: eval/thermal/success_rate
eval:
  task: auto
  trials: 10
  max_steps: null   # the simulator's default
  videos: 0

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null          # e.g. sqlite:///optuna.db to keep the study between runs
    study_name: omnivla_tabletop
    n_jobs: 1
    direction: maximize
    n_trials: 12
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: ${seed}
      n_startup_trials: 4
    params:
      backbone.policy.optimizer_lr: tag(log, interval(5e-4, 8e-3))
      train.max_steps: choice(750, 1500, 3000)

# @package hydra.launcher
# SLURM through hydra-submitit-launcher (pip install -e ".[cluster]"): every job of a sweep is one SLURM job
# with one GPU, e.g. Table I at paper scale, 9 jobs at once:
#   python train.py -m experiment=table1_representation preset=paper hydra/launcher=slurm hydra.launcher.partition=gpu
# Each job writes its own run folder (and wandb run) under the sweep folder, as on one machine; sbatch
# logs go to <sweep>/.submitit/<job id>/. Any sbatch option: hydra.launcher.additional_parameters.
defaults:
  - submitit_slurm
partition: null          # your cluster's GPU partition (`sinfo` lists them); null: the cluster's default
gpus_per_node: 1
tasks_per_node: 1        # one process per GPU (trainer.devices=1)
cpus_per_task: 8         # data loading and the sensor pipeline
mem_gb: 64
timeout_min: 720         # 12 h: a 50K-step paper-scale job and its 25-trial evaluation on one GPU
array_parallelism: 12    # the paper's largest sweep (12 jobs) at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

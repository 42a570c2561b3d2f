# Main config of `python train.py`. Each group below is one folder of conf/; override with group=option.
defaults:
  - sensor: thermal
  - representation: masked
  - segmenter: oracle
  - prompter: static
  - backbone: smolvla
  - data: synthetic
  - trainer: cpu
  - logger: default
  - preset: tiny
  - experiment: null
  - override hydra/job_logging: default
  - _self_

seed: 0
# Resume a run: ckpt_path=outputs/.../checkpoints/last.ckpt
ckpt_path: null
run_name: ${hydra:runtime.choices.backbone}-${hydra:runtime.choices.sensor}-${hydra:runtime.choices.representation}

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${run_name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra:job.num}_${run_name}
  job:
    chdir: false

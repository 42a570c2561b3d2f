# SmolVLA (lerobot). Default: a tiny random SmolVLM built offline; preset=paper loads hub_id.
plugin: smolvla
hub_id: lerobot/smolvla_base
pretrained: null
# a pretrained checkpoint must fit tensor by tensor; false: load anyway and log what did not fit
strict_load: true
# null: the checkpoint's VLM when `pretrained` is set (SmolVLM2-500M-Video-Instruct for smolvla_base)
vlm_model_name: null
# The tiny random SmolVLM (preset=paper loads pretrained weights instead). 8-pixel patches: 16 tokens per 64x64
# image (16-pixel ones gave 4), two vision layers of width 64; every TinyVLMSpec field can be set here.
tiny:
  patch_size: 8
  vision_hidden: 64
  vision_layers: 2
assets_dir: ${data.dir}/models
# The tiny backbone's CPU-scale schedule (used with `tiny`, never with pretrained weights, whose chunking
# and optimiser presets come from the checkpoint); backbone.policy below overrides it.
tiny_policy:
  chunk_size: 10
  # null: run each chunk whole, then predict the next (n_action_steps = chunk_size, lerobot's SmolVLA and Pi0
  # default). Half the chunk (5) re-planned twice as often and did worse (train_last_vlm_kv=false): the main
  # job's recipe at 1200 steps, seeds 0-2, 78/90/90% of 50 tabletop trials against 94/100/96%; MuJoCo thermal
  # at 3000 steps 52-88% against 60-88% (docs/RESULTS.md, "Whole chunks or re-planning").
  # evaluate.py n_action_steps=N overrides it
  n_action_steps: null
  num_steps: 4
  # the learning rate rises linearly over the first 100 steps, then decays (cosine) to the end of training.
  # lerobot shrinks both by max_steps / decay_steps (30000 by default), which left 0 warm-up steps: training
  # seeds 1 and 2 of the main job then ended at 48% and 22% of 50 trials, with 100 steps at 82% and 78%
  # (whole-state dropout in both)
  scheduler_warmup_steps: 100
  scheduler_decay_steps: ${train.max_steps}
  # a short schedule (preset=tiny: 1500 steps) wants a high rate: on the thermal task, at 2000 steps with a
  # 6-pixel shift, 2e-3 gave 56%, 3e-3 64% and 4e-3 80% of 25 held-out trials (docs/RESULTS.md, "How the CPU
  # recipe was found")
  optimizer_lr: 4.0e-3
# The batch preset=tiny trains this tiny backbone with (its train.batch_size reads it)
tiny_batch_size: 32
# LoRA (peft, the `lora` extra) on the language model and the action expert: r > 0 trains low-rank adapters
# there instead of their weights (everything else trains as configured); export merges them into the weights.
lora:
  r: 0
  alpha: 16
  dropout: 0.0
  target_modules: [q_proj, k_proj, v_proj, o_proj]
# SmolVLAConfig fields to set; null keeps the checkpoint's, the tiny schedule's or lerobot's value. Any other
# field takes a +, e.g. +backbone.policy.optimizer_weight_decay=0.
# A tiny random vision encoder trains (frozen random features cannot be taught where an object is); a
# pretrained one is frozen as in the paper. freeze_vision_encoder=true|false decides either way. So do the
# key/value projections of the VLM's last layer, which lerobot freezes and the action expert reads
# (train_last_vlm_kv: trained for the tiny VLM, frozen for a pretrained one).
policy:
  chunk_size: null
  n_action_steps: null
  num_steps: null
  optimizer_lr: null
  freeze_vision_encoder: null
  train_expert_only: null
  train_last_vlm_kv: null
  train_state_proj: null
  compile_model: null

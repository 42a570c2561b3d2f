# Pi0 (lerobot). Default: a tiny random PaliGemma + Gemma expert built offline; preset=paper loads hub_id.
plugin: pi0
hub_id: lerobot/pi0_base
pretrained: null
# a pretrained checkpoint must fit tensor by tensor; false: load anyway and log what did not fit
strict_load: true
# null: the checkpoint's tokenizer, else google/paligemma-3b-pt-224
tokenizer: null
# The tiny random PaliGemma (preset=paper loads pretrained weights instead): SigLIP has no pixel shuffle, so
# it reads the 64x64 frames resized to 32x32 through 8-pixel patches, 16 tokens per image as SmolVLA's tiny
# encoder gives, with two vision layers of width 64. On the thermal main job, with batches of 64
# (tiny_batch_size below), it completed 96/22/98/92% of 50 trials at training seeds 0-3; 64x64 through
# 16-pixel patches (16 tokens too, one layer of width 32) 12% of 25 at seed 0 with batches of 32
# (docs/RESULTS.md, "How the CPU recipe was found"). Every TinyPi0Spec field can be set here.
tiny:
  image_size: 32
  patch_size: 8
  vision_hidden: 64
  vision_layers: 2
assets_dir: ${data.dir}/models
# The tiny backbone's CPU-scale schedule (used with `tiny`, never with pretrained weights, whose chunking
# and optimiser presets come from the checkpoint); backbone.policy below overrides it.
tiny_policy:
  chunk_size: 10
  n_action_steps: null  # null: each chunk whole, then the next, as smolvla.yaml (lerobot's default)
  num_inference_steps: 4
  scheduler_warmup_steps: 100          # 100 steps of warm-up, then cosine decay to the end (as smolvla.yaml)
  scheduler_decay_steps: ${train.max_steps}
  optimizer_lr: 4.0e-3   # smolvla.yaml's rate: on the thermal main job (seed 0), 1e-3 gave 4% of 50 trials
# The batch preset=tiny trains this tiny backbone with (its train.batch_size reads it). Twice SmolVLA's: on the
# thermal main job, training seeds 0-3 completed 96/22/98/92% of 50 trials at 64 and 74/0/0/2% at 32; 32 for
# 3000 steps (the same samples) or a 2e-3 rate did not do it (docs/RESULTS.md, "How the CPU recipe was found")
tiny_batch_size: 64
# LoRA (peft, the `lora` extra) on the language model and the action expert: r > 0 trains low-rank adapters
# there instead of their weights (everything else trains as configured); export merges them into the weights.
lora:
  r: 0
  alpha: 16
  dropout: 0.0
  target_modules: [q_proj, k_proj, v_proj, o_proj]
# PI0Config fields to set; null keeps the checkpoint's, the tiny schedule's or lerobot's value. Any other field
# takes a +, e.g. +backbone.policy.optimizer_weight_decay=0.
policy:
  chunk_size: null
  n_action_steps: null
  num_inference_steps: null
  optimizer_lr: null
  freeze_vision_encoder: null
  train_expert_only: null
  mask_padded_actions: null
  gradient_checkpointing: null
  compile_model: null
  dtype: null

# Pi0 (lerobot). Default: a tiny random PaliGemma + Gemma expert built offline; preset=paper loads hub_id.
plugin: pi0
hub_id: lerobot/pi0_base
pretrained: null
# a pretrained checkpoint must fit tensor by tensor; false: load anyway and log what did not fit
strict_load: true
# null: the checkpoint's tokenizer, else google/paligemma-3b-pt-224
tokenizer: null
tiny: {}
assets_dir: ${data.dir}/models
# The tiny backbone's CPU-scale schedule (used with `tiny`, never with pretrained weights, whose chunking
# and optimiser presets come from the checkpoint); backbone.policy below overrides it.
tiny_policy:
  chunk_size: 10
  n_action_steps: 10
  num_inference_steps: 4
  scheduler_warmup_steps: 100          # 100 steps of warm-up, then cosine decay to the end (as smolvla.yaml)
  scheduler_decay_steps: ${train.max_steps}
  optimizer_lr: 1.0e-3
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

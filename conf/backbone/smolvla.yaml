# SmolVLA (lerobot). Default: a tiny random SmolVLM built offline; preset=paper loads hub_id.
plugin: smolvla
hub_id: lerobot/smolvla_base
pretrained: null
# a pretrained checkpoint must fit tensor by tensor; false: load anyway and log what did not fit
strict_load: true
# null: the checkpoint's VLM when `pretrained` is set (SmolVLM2-500M-Video-Instruct for smolvla_base)
vlm_model_name: null
tiny: {}
assets_dir: ${data.dir}/models
# Any SmolVLAConfig field, e.g. chunk_size, freeze_vision_encoder, train_expert_only, optimizer_lr.
policy:
  chunk_size: 10
  n_action_steps: 10
  num_steps: 4
  scheduler_warmup_steps: 10
  optimizer_lr: 1.0e-3

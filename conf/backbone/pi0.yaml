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
# Any PI0Config field, e.g. chunk_size, freeze_vision_encoder, train_expert_only, dtype.
policy:
  chunk_size: 10
  n_action_steps: 10
  num_inference_steps: 4
  scheduler_warmup_steps: 10
  optimizer_lr: 1.0e-3

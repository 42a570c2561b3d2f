# Fully sharded data parallel for Pi0 (~3.3B parameters): one FSDP unit per transformer block,
# activation checkpointing, bf16. Launch one process per node; `devices` GPUs each.
accelerator: gpu
devices: auto
num_nodes: 1
precision: bf16-mixed
strategy:
  _target_: omnivla.training.strategies.vla_fsdp
  sharding_strategy: FULL_SHARD
  activation_checkpointing: true
  cpu_offload: false

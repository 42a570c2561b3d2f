# Fully sharded data parallel, for Pi0 (~3.3B parameters) on several GPUs.
accelerator: gpu
devices: auto
num_nodes: 1
strategy: fsdp
precision: bf16-mixed

# Data parallel over `devices` GPUs per node and `num_nodes` nodes (launch one process per node).
accelerator: gpu
devices: auto
num_nodes: 1
strategy: ddp
precision: bf16-mixed

# DDP over CPU processes (gloo): tests and debugging multi-process code without GPUs.
accelerator: cpu
devices: 2
strategy: ddp
precision: 32-true

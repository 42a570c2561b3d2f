csv: true
wandb: null

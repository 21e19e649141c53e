# TorchRL's WandbLogger (pip install "torchhand[wandb]"); files under <run_dir>/wandb, and
# resume=true continues the same W&B run (its id is kept in <run_dir>/.wandb_run_id).
backend: wandb
project: torchhand
group: null          # e.g. the experiment's name, to group its seeds
tags: []
mode: null           # null: W&B's own choice (WANDB_MODE, else online); online | offline (no network; `wandb sync <run_dir>/wandb/offline-run-*` later) | disabled

# Train a forward model (thesis sections 3.5 and 4.4) on transitions from recipes.collect.
# python -m recipes.train_fm dataset=PATH latent_dim=40 batch_size=256
# Table 4.6's grid: python -m recipes.train_fm -m dataset=PATH batch_size=128,256 latent_dim=5,10,20,40
dataset: ???             # a dataset directory (or a list of them, same state layout)
latent_dim: 40           # the tanh bottleneck (thesis: 5, 10, 20, 40)
batch_size: 256          # thesis: 128, 256
loss: thesis             # thesis (eqs. 3.8-3.10) or contact (BCE contact + log regression + geodesic)
beta: 10.0               # the thesis's scale; the contact loss's rotation weight
lr: 1.0e-3
betas: [0.9, 0.999]
max_epochs: 300          # a cap; early stopping usually ends first
patience: 15             # epochs without a better validation loss
test_fraction: 0.2
val_fraction: 0.3        # of what the test set leaves
max_transitions: null    # train on a seeded random subset of N rows (all objects), null = all
encoder_hidden: [256, 128]
decoder_hidden: [128, 256]
seed: 0
progress: true
tensorboard: true
torch_threads: ${oc.decode:${oc.env:TORCHHAND_TORCH_THREADS,null}}  # null = every core; 1 per job in parallel sweeps
# (default: the environment's TORCHHAND_TORCH_THREADS, else null)
out_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/fm/${loss}-d${latent_dim}-b${batch_size}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/fm/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [dataset, hydra.launcher.n_jobs, progress, torch_threads, max_epochs]
  callbacks:
    summary:
      _target_: torchhand.training.callbacks.ForwardModelSweepSummary

# @package _global_
# Experiment 4 (Table 3.5; Table 4.6, Figure 4.4): the forward model on exp3's explore transitions,
# the batch size x latent size grid.
plan:
  name: exp4_forward_model
  kind: forward_model
  description: "The forward model trained on the explore transitions exp3 recorded, batch size x latent size (thesis Table 4.6)."
  data_from: exp3_curriculum
  data_run: explore
  grid:
    batch_size: [128, 256]
    latent_dim: [5, 10, 20, 40]
  chosen: {batch_size: 256, latent_dim: 40}   # the model exp5 uses (the thesis's choice)
  train_fm: {loss: contact}                    # torchhand's contact loss; loss: thesis for the thesis's

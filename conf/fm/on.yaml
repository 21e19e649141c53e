# The policy sees the forward model's latent code instead of the state (thesis Figure 3.2).
enabled: true
checkpoint: null                   # null = the default model shipped with torchhand

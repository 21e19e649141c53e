# The policy sees the forward model's latent code instead of the state (thesis Figure 3.2).
enabled: true
checkpoint: null                   # null = the default model shipped with torchhand
critic: state                      # the critic's input: state, or latent (the thesis's future-work idea)

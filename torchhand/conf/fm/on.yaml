# The policy sees the forward model's latent code instead of the state (thesis Figure 3.2).
enabled: true
checkpoint: null                   # null = the default model shipped with torchhand
mode: frozen                       # frozen (the thesis), finetune, auxiliary, self_predictive (docs/representations.md)
inputs: latent                     # latent (the code alone) or latent+state (the code beside the state)
critic: null                       # state, latent (the code, as the policy), or null: the mode's own
                                   # (state for frozen and finetune; the shared encoder for auxiliary, self_predictive)
aux_coeff: 1.0                     # weight of the auxiliary / self-predictive loss beside the RL loss
target_tau: 0.01                   # self_predictive: the target encoder's moving-average rate
encoder_lr: null                   # finetune/auxiliary/self_predictive: the encoder's own learning rate (null: the agent's)
encoder_warmup: 0                  # frames over which the encoder's rate rises from 0 (0: none)

enabled: false
checkpoint: null
mode: frozen
inputs: latent
critic: null
aux_coeff: 1.0
target_tau: 0.01

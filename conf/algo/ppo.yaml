# PPO: Table 4.1 (2 x 256, entropy 0.1); the rest from torchrl's MuJoCo PPO reference.
name: ppo
hidden_sizes: [256, 256]
frames_per_batch: 2048
minibatch_size: 64
epochs: 10
max_grad_norm: 0.5
anneal_lr: true
gae:
  _target_: torchrl.objectives.value.GAE
  _partial_: true
  gamma: 0.99
  lmbda: 0.95
  average_gae: false
loss:
  _target_: torchrl.objectives.ClipPPOLoss
  _partial_: true
  clip_epsilon: 0.2
  entropy_coeff: 0.1               # Table 4.1; set explicitly (torchrl 0.15 has no safe default)
  critic_coeff: 0.25
  loss_critic_type: l2
  normalize_advantage: true
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 3.0e-4
  eps: 1.0e-5

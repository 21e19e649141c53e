# PPO: Table 4.1 (2 x 256, entropy 0.1); the rest from torchrl's MuJoCo PPO reference, with
# batches sized for a batch of hands: 128 steps of 32 hands, minibatches of 512 (reference: 64 on
# one env), which keeps updates from dominating the run (docs/configs.md).
name: ppo
hidden_sizes: [256, 256]
frames_per_batch: 4096
minibatch_size: 512
epochs: 10
max_grad_norm: 0.5
anneal_lr: true
compile: false                     # torch.compile of the loss: 1.45x -> 1.25x the plain update, but ~8 s to compile against
                                   # ~1 % of a 700k-frame run saved (benchmarks/README.md): off
gae:
  _target_: torchrl.objectives.value.GAE
  _partial_: true
  gamma: 0.99
  lmbda: 0.95
  average_gae: false
loss:
  # torchrl's ClipPPOLoss, its log importance ratio bounded to +-20 before exp: without the bound
  # saturated tanh actions overflow it to inf and the loss to NaN (torchhand/objectives/ppo.py)
  _target_: torchhand.objectives.BoundedRatioPPOLoss
  _partial_: true
  log_ratio_bound: 20.0
  clip_epsilon: 0.2
  entropy_coeff: 0.1               # Table 4.1; set explicitly (torchrl 0.15 has no safe default)
  critic_coeff: 0.25
  loss_critic_type: l2
  normalize_advantage: true
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  foreach: true                    # one fused update over all parameters: much faster on CPU
  lr: 3.0e-4
  eps: 1.0e-5

# SAC: Table 4.1 (2 x 256, replay buffer 10000); the rest from torchrl's SAC reference.
name: sac
hidden_sizes: [256, 256]
frames_per_batch: 1024                # 32 steps of 32 hands
init_random_frames: 25600              # torchrl reference 25000, in whole batches
utd_ratio: 1.0                     # gradient updates per collected frame
batch_size: 256
buffer_size: 10000
gamma: 0.99
her: null                          # hindsight relabelling of the goal (task=rotate): future, final or episode; null: off
her_ratio: 0.8                     # the share of each minibatch relabelled (HER's replay_k=4)
max_grad_norm: null
compile: true                      # torch.compile of the loss and the optimizer step: 1.40x -> 1.19x the plain-PyTorch step,
                                   # ~30 s to compile, paid back after ~5k updates (benchmarks/README.md); eager without a C++ compiler
loss:
  _target_: torchrl.objectives.SACLoss
  _partial_: true
  num_qvalue_nets: 2
  loss_function: l2
  alpha_init: 1.0
  delay_qvalue: true
target_update:
  _target_: torchrl.objectives.SoftUpdate
  _partial_: true
  eps: 0.995
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  foreach: true                    # one fused update over all parameters: much faster on CPU
  lr: 3.0e-4

# CrossQ (Bhatt et al. 2024, torchrl.objectives.CrossQLoss): SAC without target networks, its
# critics batch-renormalized over the current and next transitions in one pass. The paper's
# settings but for width (2 x 256 here, the paper's critics are 2 x 2048: ~60x the compute on 2
# cores) and the actor's 3-step delay (not in torchrl's loss). Buffer as conf/algo/tqc.yaml.
name: crossq
hidden_sizes: [256, 256]
frames_per_batch: 1024
init_random_frames: 25600
utd_ratio: 0.25
batch_size: 256
buffer_size: 200000
gamma: 0.99
her: null                          # hindsight relabelling of the goal (task=rotate): future, final or episode; null: off
her_ratio: 0.8                     # the share of each minibatch relabelled (HER's replay_k=4)
max_grad_norm: null
compile: false                        # not measured compiled (vmapped batch renormalization)
critic:
  out_features: 1
  batch_renorm:                       # torchhand.models.CappedBatchRenorm1d
    momentum: 0.01
    warmup_steps: 100000              # updates before the running statistics take over (the paper's)
loss:
  _target_: torchrl.objectives.CrossQLoss
  _partial_: true
  num_qvalue_nets: 2
  loss_function: l2
  alpha_init: 1.0
target_update: null                   # no target networks
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  foreach: true
  lr: 1.0e-3
  betas: [0.5, 0.999]                 # the paper's: a low beta1 steadies the normalized critic

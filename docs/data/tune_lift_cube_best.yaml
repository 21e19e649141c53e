# @package _global_
# best trial 0 of study lift_cube: 0.316406 (80000 frames, 64 episodes); fixed: task=lift object=cube algo=ppo torch_threads=1
defaults:
- override /synergy: full20
algo:
  optimizer:
    lr: 0.0002434241887147949
  anneal_lr: false
  loss:
    entropy_coeff: 0.0008842491792166291
    clip_epsilon: 0.17828129806562254
  epochs: 15
  minibatch_size: 256
  frames_per_batch: 2048
  gae:
    gamma: 0.9848605138710285
    lmbda: 0.8658361888563975
  hidden_sizes:
  - 512
  - 256
env:
  num_envs: 64
  obs_norm: false

# @package _global_
# best trial 10 of study explore_cube: 11.1406 (80000 frames, 64 episodes); fixed: task=explore object=cube algo=ppo torch_threads=1
defaults:
- override /synergy: full20
algo:
  optimizer:
    lr: 0.0013844561196042168
  anneal_lr: false
  loss:
    entropy_coeff: 0.00010125230925488044
    clip_epsilon: 0.2551395405683199
  epochs: 12
  minibatch_size: 1024
  frames_per_batch: 4096
  gae:
    gamma: 0.9553561559448216
    lmbda: 0.8645971470889373
  hidden_sizes:
  - 256
  - 256
env:
  num_envs: 16
  obs_norm: true

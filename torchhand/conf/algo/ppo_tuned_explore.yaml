# The tuned recipe's explore entry: the best trial of the explore/cube study (conf/tune/explore_cube.yaml:
# 80k-frame trials; docs/tuning.md; its trials and scores: docs/results-tuning.md). The study also chose
# synergy=full20, env.num_envs=16 and env.obs_norm=true: pass them with it (exp2_cube's explore_study).
# Unlike ppo_tuned (the lift study's winner) it keeps the thesis's 2 x 256 networks and 4096-frame
# batches, and takes larger steps: a constant learning rate of 1.4e-3, 12 epochs of 1024-frame
# minibatches, a short horizon (gamma 0.955, lambda 0.865) and almost no entropy bonus.
defaults:
  - ppo
  - _self_

name: ppo_tuned_explore
agent: ppo
hidden_sizes: [256, 256]
frames_per_batch: 4096
minibatch_size: 1024
epochs: 12
anneal_lr: false
gae:
  gamma: 0.9553561559448216
  lmbda: 0.8645971470889373
loss:
  clip_epsilon: 0.2551395405683199
  entropy_coeff: 0.00010125230925488044
optimizer:
  lr: 0.0013844561196042168

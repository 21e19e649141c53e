# PPO with the best hyperparameters of the lift/cube study (conf/tune/lift_cube.yaml: 10 trials of
# 80k frames; its trial 0 reached 0.316 of the steps off the palm at 80k frames over 64 episodes,
# where the thesis's settings are at ~0.05 at 70k). The study also chose synergy=full20,
# env.num_envs=64 and env.obs_norm=false: pass them with it (docs/results-tuning.md). It was
# recipes.train's default for explore until 2026-12-17 (better than the thesis's settings on both
# shared seeds at 1.5M frames), when the explore study's winner (ppo_tuned_explore) replaced it.
defaults:
  - ppo
  - _self_

name: ppo_tuned
agent: ppo
hidden_sizes: [512, 256]
frames_per_batch: 2048
minibatch_size: 256
epochs: 15
anneal_lr: false
gae:
  gamma: 0.9848605138710285
  lmbda: 0.8658361888563975
loss:
  clip_epsilon: 0.17828129806562254
  entropy_coeff: 0.0008842491792166291
optimizer:
  lr: 0.0002434241887147949

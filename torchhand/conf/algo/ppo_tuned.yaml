# PPO with the best hyperparameters of the lift/cube study (conf/tune/lift_cube.yaml, 80k-frame
# trials). The study also chose synergy=full20, env.num_envs=64 and env.obs_norm=false: pass them
# with it. Kept under its own name (no longer a recipes.train default, since ppo_tuned_explore beat
# it on explore) because runs and experiments name it; its numbers: docs/results-tuning.md.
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

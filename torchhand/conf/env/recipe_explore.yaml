# recipes.train's default for explore (conf/train.yaml): the tuned recipe's 64 hands, no observation normalization
defaults:
  - default
  - _self_

num_envs: 64
obs_norm: false

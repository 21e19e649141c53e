# recipes.train's default for explore (conf/train.yaml): the explore study's 16 hands, with observation normalization
defaults:
  - default
  - _self_

num_envs: 16
obs_norm: true

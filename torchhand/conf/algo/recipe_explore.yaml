# recipes.train's default for explore (conf/train.yaml): the tuned recipe
defaults:
  - ppo_tuned
  - _self_

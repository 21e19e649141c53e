# recipes.train's default for stabilize (conf/train.yaml): the thesis's settings (not tuned for stabilize)
defaults:
  - ppo
  - _self_

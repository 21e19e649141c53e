# recipes.train's default for rotate (conf/train.yaml): the thesis's settings (not tuned for rotate)
defaults:
  - ppo
  - _self_

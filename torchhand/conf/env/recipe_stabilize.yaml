# recipes.train's default for stabilize (conf/train.yaml): the thesis's settings
defaults:
  - default
  - _self_

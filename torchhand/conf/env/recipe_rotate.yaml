# recipes.train's default for rotate (conf/train.yaml): the thesis's settings
defaults:
  - default
  - _self_

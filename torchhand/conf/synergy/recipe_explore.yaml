# recipes.train's default for explore (conf/train.yaml): the explore study's 20 actuators
defaults:
  - full20
  - _self_

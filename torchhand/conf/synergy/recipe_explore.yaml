# recipes.train's default for explore (conf/train.yaml): the tuned recipe's 20 actuators
defaults:
  - full20
  - _self_

# recipes.train's default for stabilize (conf/train.yaml): the thesis's ad hoc synergies
defaults:
  - adhoc
  - _self_

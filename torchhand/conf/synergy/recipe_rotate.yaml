# recipes.train's default for rotate (conf/train.yaml): the thesis's ad hoc synergies
defaults:
  - adhoc
  - _self_

# recipes.train's default for lift (conf/train.yaml): the thesis's ad hoc synergies (algo/recipe_lift.yaml says why)
defaults:
  - adhoc
  - _self_

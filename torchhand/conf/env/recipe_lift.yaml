# recipes.train's default for lift (conf/train.yaml): the thesis's settings (algo/recipe_lift.yaml says why)
defaults:
  - default
  - _self_

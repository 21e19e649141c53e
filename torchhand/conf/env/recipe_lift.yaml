# recipes.train's default for lift (conf/train.yaml): the thesis's 32 hands with observation
# normalization, as the lift recipe was measured (algo/recipe_lift.yaml)
defaults:
  - default
  - _self_

# recipes.train's default for lift (conf/train.yaml): all 20 actuators (algo/recipe_lift.yaml says why)
defaults:
  - full20
  - _self_

# recipes.train's default for lift (conf/train.yaml): the tuned recipe's lift entry, ppo_tuned_lift
# (the thesis's PPO without the entropy bonus), with all 20 actuators (synergy/recipe_lift.yaml) and
# the drop weight -250 (task_recipe/lift.yaml): exp2_cube's lift_full20_drop, which beat the
# thesis's settings on the cube seed for seed at 700k frames (docs/results-tuning.md)
defaults:
  - ppo_tuned_lift
  - _self_

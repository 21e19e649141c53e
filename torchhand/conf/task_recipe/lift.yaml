# @package task
# recipes.train's reward setting for lift (conf/train.yaml), beside algo/synergy recipe_lift: with
# all 20 actuators a policy can throw the object off the hand, which eq. 3.5's drop weight of -10
# pays better than holding it on the palm (about -20 against about -200 over 100 steps; the egg,
# which rolls, is thrown within 8 steps). -250 outweighs the worst whole episode on the palm (per
# step at worst -1 - 10 * (0.1 + 0.04) = -2.4 for the egg, -240 over 100 steps). The share of steps
# off the palm, the task's metric, does not depend on it. docs/results-tuning.md.
options:
  weights:
    drop: -250.0

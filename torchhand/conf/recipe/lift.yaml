# recipes.train's recipe for lift (conf/train.yaml), exp2_cube's lift_full20_drop: it beat the
# thesis's settings on the cube seed for seed at the thesis's 700k frames (docs/results.md, lift).
# The thesis's PPO without the entropy bonus, on all 20 actuators; with all 20 a policy can throw
# the object off the hand, which eq. 3.5's drop weight of -10 pays better than holding it on the
# palm, so the drop weight is -250, more than the worst whole episode on the palm costs (per step at
# worst -1 - 10 * (0.1 + 0.04) = -2.4 for the egg, -240 over 100 steps). The task's metric, the
# share of steps off the palm, does not depend on it. Whatever is picked on the command line wins.
algo: ppo_tuned_lift
synergy: full20
task:
  options:
    weights:
      drop: -250.0

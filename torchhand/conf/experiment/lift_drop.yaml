# @package _global_
# Not in the thesis: why the tuned recipe "lifts" the egg to 0.31 of the steps off the palm while
# its episodes last ~7 steps. Eq. 3.5 pays -2 per step on the palm at rest (palm -1, height
# 10 * (h - h_s) = -1) and -10 once on a drop, which ends the episode: dropping the egg at once
# (about -20) beats holding it on the palm for 100 steps (about -200), and the full20 action space
# (the wrist among the 20 actuators) can roll the egg off. A drop weight that outweighs the worst
# whole episode on the palm removes that incentive: per step at worst -1 - 10 * (0.1 + 0.04) = -2.4
# for the egg (drop threshold 0.04 m below rest), so -240 over 100 steps; -250 is used.
plan:
  name: lift_drop
  kind: runs
  description: "The tuned recipe on lift/egg with the thesis's drop weight (-10) and one that outweighs any episode on the palm (-250)."
  objects: [egg]
  runs:
    lift_tuned: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    lift_tuned_drop250: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, task.options.weights.drop=-250.0]
  compare: [[lift_tuned_drop250, lift_tuned]]
  eval_objects: []

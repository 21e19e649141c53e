# @package _global_
# Not in the thesis: the tuned recipe (conf/algo/ppo_tuned.yaml and the settings its study chose)
# lifting the egg and the pen at the thesis's lift budget; its best seeds ship as the zoo's
# lift-egg and lift-pen (torchhand/models/zoo/PROVENANCE.md).
plan:
  name: lift_objects
  kind: runs
  description: "The tuned recipe on lift for the egg and the pen (exp2's lift_tuned on the other objects)."
  objects: [egg, pen]
  runs:
    lift_tuned: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
  eval_objects: []

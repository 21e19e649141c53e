# @package _global_
# Not in the thesis: the tuned recipe (conf/algo/ppo_tuned.yaml and the settings its study chose)
# lifting the egg and the pen at the thesis's lift budget; its best seeds ship as the zoo's
# lift-egg and lift-pen (torchhand/models/zoo/PROVENANCE.md).
plan:
  name: lift_objects
  kind: runs
  description: "The tuned recipes and the thesis's settings on lift for the egg and the pen (exp2's lift, lift_tuned and lift_full20 on the other objects)."
  objects: [egg, pen]
  runs:
    lift_tuned: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    # the thesis's settings and exp2_cube's lift_full20 (the thesis's PPO on all 20 actuators
    # without the entropy bonus) on the same objects: the README's main command lifts the egg, so
    # a lift default chosen on the cube has to be measured there too
    lift: [task=lift]
    lift_full20: [task=lift, synergy=full20, algo.loss.entropy_coeff=0.0]
    # the same with lift_tuned_drop's drop weight (-250, outweighs a whole episode on the palm): with
    # all 20 actuators the egg can be thrown off the hand, which eq. 3.5's -10 pays (lift_full20 on the
    # egg: 8-step training episodes by 100k frames)
    lift_full20_drop: [task=lift, synergy=full20, algo.loss.entropy_coeff=0.0, task.options.weights.drop=-250.0]
  compare: [[lift_full20, lift], [lift_full20_drop, lift], [lift_tuned, lift]]
  eval_objects: []

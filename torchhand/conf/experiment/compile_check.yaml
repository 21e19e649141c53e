# @package _global_
# Not in the thesis: does algo.compile=true (torch.compile of the loss and, for SAC, the optimizer
# step) learn as eager does? The same runs but the switch, seed for seed; compiled kernels fuse
# float32 ops differently, so the runs part after the first updates and must agree only within
# the seed-to-seed spread. A setting that learns within the short budget: the tuned recipe on
# lift/egg with the drop weight that removes the drop exploit (lift_drop.yaml: 0.36 and 0.71 at
# 71,680 frames); the thesis's PPO barely leaves the random policy there (0.03-0.04 against 0.05).
plan:
  name: compile_check
  kind: runs
  description: "algo.compile=false vs true on lift/egg (the tuned recipe, drop weight -250), equal frames, seed for seed."
  objects: [egg]
  runs:
    lift_eager: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, task.options.weights.drop=-250.0, algo.compile=false]
    lift_compiled: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, task.options.weights.drop=-250.0, algo.compile=true]
  compare: [[lift_compiled, lift_eager]]
  eval_objects: []

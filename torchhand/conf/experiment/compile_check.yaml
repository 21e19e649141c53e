# @package _global_
# Not in the thesis: does algo.compile=true (torch.compile of the loss and, for SAC, the optimizer
# step) learn as eager does? The same runs but the switch, seed for seed; compiled kernels fuse
# float32 ops differently, so the runs part after the first updates and must agree only within
# the seed-to-seed spread (the learning test's setting: lift on the egg, the thesis's PPO).
plan:
  name: compile_check
  kind: runs
  description: "algo.compile=false vs true on lift/egg (the thesis's PPO), equal frames, seed for seed."
  objects: [egg]
  runs:
    lift_eager: [task=lift, algo=ppo, algo.compile=false]
    lift_compiled: [task=lift, algo=ppo, algo.compile=true]
  compare: [[lift_compiled, lift_eager]]
  eval_objects: []

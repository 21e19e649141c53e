# @package _global_
# Experiment 1 (Table 3.5; Tables 4.1, 4.2): PPO vs SAC on the cube, explore and stabilize, equal frames.
defaults:
  - override /object: cube
plan:
  name: exp1_ppo_vs_sac
  kind: runs
  equal_frames: true   # each pair trains exactly the same frames (whole batches of both algorithms)
  description: "PPO vs SAC on the cube (thesis Tables 4.1, 4.2): the same frames for both; explore at 300k (Table 4.1), stabilize at 100k."
  runs:
    explore_ppo: [task=explore, algo=ppo, total_frames=300000]
    explore_sac: [task=explore, algo=sac, total_frames=300000]
    stabilize_ppo: [task=stabilize, algo=ppo]
    stabilize_sac: [task=stabilize, algo=sac]
  eval_objects: []

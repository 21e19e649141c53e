# The tuned recipe's lift entry: the thesis's PPO (Table 4.1's 2 x 256 networks, 4096-frame
# batches, 10 epochs, learning rate decayed to 0) without the entropy bonus, on all 20 actuators
# (pass synergy=full20 with it; recipes.train's lift default does, conf/train.yaml), because at the
# thesis's 700k frames it beat the thesis's settings seed for seed on the cube and learns faster
# (exp2_cube's lift_full20; numbers: docs/results.md, lift, and docs/results-tuning.md).
# Why not ppo_tuned with per-task values: ppo_tuned (the lift study's 80k-frame winner) keeps its
# meaning for every run and experiment that names it, and on lift it won one seed of two.
# An entropy bonus of 0.1 on a tanh-Gaussian over 20 actuators keeps the policy near random; 0
# is Stable-Baselines3's default and the peer comparison's setting (benchmarks/README.md).
defaults:
  - ppo
  - _self_

name: ppo_tuned_lift
agent: ppo
loss:
  entropy_coeff: 0.0

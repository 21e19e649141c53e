# recipes.train's default for lift (conf/train.yaml): the thesis's settings. The tuned recipe
# (algo=ppo_tuned synergy=full20 env.num_envs=64 env.obs_norm=false) learns lift ~4x faster but has
# not beaten them on every seed at 700k frames (docs/results.md, "Tuning"), so it is not the default yet
defaults:
  - ppo
  - _self_

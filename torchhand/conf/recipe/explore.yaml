# recipes.train's recipe for explore (conf/train.yaml): the explore study's winner with the study's
# action space, hands and normalization, exp2_cube's explore_study. At the thesis's 1.5M frames its
# worst seed beat the thesis's settings' best (docs/results.md, explore), at ~3x the frames per
# second of ppo_tuned. Whatever is picked on the command line wins.
algo: ppo_tuned_explore
synergy: full20
env:
  num_envs: 16
  obs_norm: true

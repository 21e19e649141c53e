# recipes.train's default for explore (conf/train.yaml): the explore study's winner, confirmed at
# the thesis's 1.5M frames (exp2_cube's explore_study, seeds 0-3: 14.74, 15.12, 15.71 and 16.80
# orientations per episode against 11.88 and 10.83 for the thesis's settings, seeds 0-1: its worst
# seed above their best; docs/results-campaign.md), at
# about 3x the frames per second of ppo_tuned, the default before 2026-12-17
defaults:
  - ppo_tuned_explore
  - _self_

# recipes.train's default for explore (conf/train.yaml): the explore study's winner, because at
# the thesis's 1.5M frames its worst seed beat the thesis's settings' best (and it runs at ~3x
# ppo_tuned's frames per second): docs/results.md, explore, and docs/results-campaign.md.
defaults:
  - ppo_tuned_explore
  - _self_

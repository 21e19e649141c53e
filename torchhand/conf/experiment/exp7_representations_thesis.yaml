# @package _global_
# Experiment 7 with the thesis's own controller settings (algo=ppo, ad hoc synergies, relative
# control, obs normalization) instead of the tuned recipe: on the egg the tuned recipe learns lift
# slowly (31 % of steps off the palm after 700k frames, docs/results-tuning.md), while the thesis's
# settings with fm=on pass 70 % within 100k training frames (the README's main command), so the
# comparison of representations is run with both recipes.
plan:
  name: exp7_representations_thesis
  kind: runs
  description: "State vs the forward model's code (frozen, finetune, auxiliary, self_predictive) on explore and lift, every object, the thesis's settings."
  objects: [cube, egg, pen]
  runs:
    explore_state: [task=explore]
    explore_frozen: [task=explore, fm=on, fm.mode=frozen]
    explore_finetune: [task=explore, fm=on, fm.mode=finetune]
    explore_auxiliary: [task=explore, fm=on, fm.mode=auxiliary]
    explore_self_predictive: [task=explore, fm=on, fm.mode=self_predictive]
    lift_state: [task=lift]
    lift_frozen: [task=lift, fm=on, fm.mode=frozen]
    lift_finetune: [task=lift, fm=on, fm.mode=finetune]
    lift_auxiliary: [task=lift, fm=on, fm.mode=auxiliary]
    lift_self_predictive: [task=lift, fm=on, fm.mode=self_predictive]
  eval_objects: []

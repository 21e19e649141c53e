# @package _global_
# Experiment 5 (Table 3.5; Tables 4.7-4.10): exp3 again, the policy on exp4's latent code.
plan:
  name: exp5_fm_vs_controller
  kind: curriculum
  description: "Exp3 repeated with fm=on on exp4's chosen forward model; every period's model evaluated on every object (thesis Tables 4.7-4.9), beside exp3's controller, and averaged (Table 4.10)."
  fm_from: exp4_forward_model
  compare_with: exp3_curriculum
  curriculum: [cube, egg, pen, cube, pen, egg, cube]
  period_frames: 200000
  runs:
    explore: [task=explore]
    rotate: [task=rotate]
    lift: [task=lift]
  eval_objects: [cube, egg, pen]

# @package _global_
# Experiment 6 (Table 3.5; Tables 4.11, 4.12): 18 DoF vs human vs ad hoc synergies, cube, explore.
defaults:
  - override /object: cube
plan:
  name: exp6_synergies
  kind: runs
  description: "The explore task on the cube with 18 independent DoF, human (ContactPose) and ad hoc synergies (thesis Tables 4.11, 4.12)."
  runs:
    full18: [task=explore, synergy=full18]
    human: [task=explore, synergy=human]
    adhoc: [task=explore, synergy=adhoc]
  eval_objects: []

# @package _global_
# Experiment 3 (Table 3.5; Table 4.5): one controller per task through the object curriculum,
# each period starting from the previous period's policy; explore data recorded on the way (exp4).
plan:
  name: exp3_curriculum
  kind: curriculum
  description: "One controller per task trained through Cube -> Egg -> Pen -> Cube -> Pen -> Egg -> Cube, 200k frames per period, each period from the previous period's policy (thesis Table 4.5); every period's model evaluated on every object (Tables 4.7-4.9, without the forward model)."
  curriculum: [cube, egg, pen, cube, pen, egg, cube]
  period_frames: 200000
  runs:
    explore: [task=explore, collect=true]
    rotate: [task=rotate]
    lift: [task=lift]
  eval_objects: [cube, egg, pen]

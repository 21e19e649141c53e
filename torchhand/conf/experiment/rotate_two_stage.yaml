# @package _global_
# Not in the thesis: the two-stage rotate recipe (docs/tasks.md, docs/results.md rotate), as one
# resumable command per seed set instead of two recipes.train commands per seed:
#   python -m recipes.experiment experiment=rotate_two_stage budget=paper seeds=[0,1,2,3] "plan.objects=[egg]" torch_threads=1
# 1. spin: a goal-free stage (reward: the clipped turn rate about the task's axis, a drop penalty)
#    with the off-axis penalty ramped in from 600k frames, stopped at 1.6M of its 2M frames
#    (stop_frames: its learning rate is still a fifth of the start's there);
# 2. goal: 400k frames from the spin stage's policy with the off-axis penalty at full weight, an
#    entropy bonus, a lower learning rate, the state normalization's forgetting off
#    (env.obs_norm_decay=1.0: the egg's second stage collapsed without) and best.pt kept.
# This is the egg's recipe (IQM 3.05 goals per episode over seeds 0-2); the cube's documented rows
# ran without the ramp and with the default decay. Evaluation is always the thesis's task: 1000
# steps, goals 30-180 degrees, 15 degrees tolerance. budget=short scales every stage's frames (and
# stop_frames) by a tenth; the ramp's frames are absolute, so a short spin stage never reaches it.
plan:
  name: rotate_two_stage
  kind: stages
  description: "Rotate: a goal-free spin stage (off-axis penalty ramped in, stopped at 1.6M of 2M frames), then 400k frames of the second stage (off-axis -1, entropy 0.01, lr 6e-5, obs_norm_decay 1.0, keep_best), every object."
  objects: [cube, egg, pen]
  runs:
    z: [task=rotate, task.options.axis=z]
    x: [task=rotate, task.options.axis=x]
  stages:
    spin:
      - total_frames=2000000
      - stop_frames=1597440
      - task.options.weights.spin=1.0
      - task.options.weights.key_orientation=0
      - task.options.weights.goal=0
      - task.options.weights.drop=-100
      - "task.train_options.schedule={weights.off_axis: {start: 0, end: -1, frames: 1400000, begin: 600000}}"
    goal:
      - total_frames=400000
      - task.options.weights.spin=1.0
      - task.options.weights.key_orientation=0
      - task.options.weights.goal=0
      - task.options.weights.drop=-100
      - task.options.weights.off_axis=-1
      - algo.optimizer.lr=6e-5
      - algo.loss.entropy_coeff=0.01
      - env.obs_norm_decay=1.0
      - keep_best=true
      - eval_every=32768
  eval_objects: []

# Task 2 (Alg. 3.2, eq. 3.4, Table 4.3): goal observed, fixed start, 1000-step episodes.
# Every default is the class's (RotateTask, torchhand/tasks/rotate.py: its env_defaults, constructor defaults,
# default_weights and total_frames; torchhand.conf stores them as task_defaults/rotate). This file
# holds only what the config changes from it: nothing, for the thesis's task. Every option, with
# its value: `python -m recipes.train task=rotate --cfg job --package task`; what each means:
# docs/tasks.md.
defaults:
  - /task_defaults/rotate@_here_
  - _self_

# Task 3 (eq. 3.5, Table 4.3).
# Every default is the class's (LiftTask, torchhand/tasks/lift.py: its env_defaults, constructor defaults,
# default_weights and total_frames; torchhand.conf stores them as task_defaults/lift). This file
# holds only what the config changes from it: nothing, for the thesis's task. Every option, with
# its value: `python -m recipes.train task=lift --cfg job --package task`; what each means:
# docs/tasks.md.
defaults:
  - /task_defaults/lift@_here_
  - _self_

# Task 1 (Alg. 3.1, Table 4.3).
# Every default is the class's (ExploreTask, torchhand/tasks/explore.py: its env_defaults, constructor defaults,
# default_weights and total_frames; torchhand.conf stores them as task_defaults/explore). This file
# holds only what the config changes from it: nothing, for the thesis's task. Every option, with
# its value: `python -m recipes.train task=explore --cfg job --package task`; what each means:
# docs/tasks.md.
defaults:
  - /task_defaults/explore@_here_
  - _self_

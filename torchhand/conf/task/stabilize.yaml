# Experiment 1's shaking-hand task (Table 4.1).
# Every default is the class's (StabilizeTask, torchhand/tasks/stabilize.py: its env_defaults, constructor defaults,
# default_weights and total_frames; torchhand.conf stores them as task_defaults/stabilize). This file
# holds only what the config changes from it: nothing, for the thesis's task. Every option, with
# its value: `python -m recipes.train task=stabilize --cfg job --package task`; what each means:
# docs/tasks.md.
defaults:
  - /task_defaults/stabilize@_here_
  - _self_

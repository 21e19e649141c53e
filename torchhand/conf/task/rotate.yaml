# Task 2 (Alg. 3.2, eq. 3.4, Table 4.3): goal observed, fixed start, 1000-step episodes
name: rotate
total_frames: 800000
options:
  randomize_position: false
  randomize_orientation: false
  max_steps: 1000
  goal_in_state: true
  axis: z
  tolerance: 0.2617993877991494     # 15 degrees
  min_turn: 0.5235987755982988      # 30 degrees: the smallest goal turn (eq. 3.4)
  max_turn: 3.141592653589793       # 180 degrees: the largest (a goal curriculum schedules it)
  key_spacing: 0.5235987755982988   # 30 degrees between the key orientations on the way (Alg. 3.2)
  goal_obs: absolute                # absolute (goal_quat, the thesis) | relative (goal_rel_quat, goal_error) | both
  max_rate: 1.0                     # rad/s: the clip of turn_rate, spin and tilt
  spin_direction: 1                 # spin's direction about the axis: +1 counter-clockwise, -1
  # progress, turn_rate, spin, tilt, off_axis, action_rate, pose: not in the thesis, off (docs/tasks.md)
  weights: {key_orientation: 1.0, goal: 20.0, drop: -10.0, progress: 0.0, turn_rate: 0.0, spin: 0.0, tilt: 0.0, off_axis: 0.0, action_rate: 0.0, pose: 0.0}
train_options:                      # the training env only; every evaluation is the thesis's task above
  goal_timeout: null                # steps without a goal before a training episode is truncated (null: none)
  # values ramped linearly over the training frames, e.g. a tilt penalty ramped in and a goal
  # curriculum: {weights.tilt: {start: 0, end: -0.1, frames: 400000}, max_turn: {start: 1.05, end: 3.1416, frames: 800000}}
  schedule: null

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
  weights: {key_orientation: 1.0, goal: 20.0, drop: -10.0, progress: 0.0}  # progress: not in the thesis (docs/tasks.md)

# Task 3 (eq. 3.5, Table 4.3)
name: lift
total_frames: 700000
options:
  randomize_position: true
  randomize_orientation: true
  max_steps: 100
  height_ref: null                  # h_s; null = resting height + 0.1 m
  weights: {palm: 1.0, height: 10.0, drop: -10.0}

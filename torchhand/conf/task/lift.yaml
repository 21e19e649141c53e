# Task 3 (eq. 3.5, Table 4.3)
name: lift
total_frames: 700000
options:
  randomize_position: true
  randomize_orientation: true
  max_steps: 100
  height_ref: null                  # h_s; null = resting height + 0.1 m
  weights: {palm: 1.0, height: 10.0, drop: -10.0}
train_options:                      # the training env only (docs/tasks.md, "Training schedules"); evaluation never sees them
  schedule: null                    # values ramped over the training frames, e.g. {weights.drop: {start: 0, end: -10, frames: 200000}}

# Task 1 (Alg. 3.1, Table 4.3)
name: explore
total_frames: 1500000
options:
  randomize_position: false
  randomize_orientation: true
  max_steps: 100
  key_tolerance: 0.3490658503988659  # 20 degrees
  weights: {novelty: 1.0, key_90: 3.0, key_180: 6.0, drop: -10.0}
train_options:                      # the training env only (docs/tasks.md, "Training schedules"); evaluation never sees them
  schedule: null                    # values ramped over the training frames, e.g. {weights.drop: {start: 0, end: -10, frames: 200000}}

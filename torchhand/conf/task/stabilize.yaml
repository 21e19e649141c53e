# Experiment 1's shaking-hand task (Table 4.1)
name: stabilize
total_frames: 100000
options:
  randomize_position: false
  randomize_orientation: false
  max_steps: 100
  initial_wrist: random
  shake_std: 0.05
  weights: {drop: -20.0}
train_options:                      # the training env only (docs/tasks.md, "Training schedules"); evaluation never sees them
  schedule: null                    # values ramped over the training frames, e.g. {weights.drop: {start: 0, end: -10, frames: 200000}}

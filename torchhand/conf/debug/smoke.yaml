# @package _global_
# Shrinks everything for tests and quick looks: a few thousand frames, two eval episodes.
total_frames: 4096
eval_episodes: 2
checkpoint_every: 2048
progress: false
task:
  options:
    max_steps: 100
algo:
  frames_per_batch: 1024
  compile: false                    # a few dozen updates: compiling them (~30 s) would cost more than it saves

# Tests and quick looks: 3 tiny trials on lift, pruning from the second evaluation on.
name: smoke
direction: maximize
n_trials: 3
frames: 2048
eval_every: 1024
eval_episodes: 2
seed: 0
overrides: [task=lift, object=egg, algo=ppo, debug=smoke, logger=none, algo.frames_per_batch=512]
pruner: {type: median, n_startup_trials: 1, n_warmup_steps: 0}
space:
  algo.optimizer.lr: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
  algo.epochs: {type: int, low: 1, high: 3}
  synergy: {type: categorical, choices: [adhoc, full20]}

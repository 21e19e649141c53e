# PPO on explore with the cube (docs/tuning.md). python -m recipes.tune tune=explore_cube
# Two processes with the same command share the study (SQLite); a killed one resumes where it stopped.
name: explore_cube
direction: maximize                  # of the trained policy's distinct orientations per episode
n_trials: 10                         # finished (complete or pruned) trials the study aims at
frames: 80000                        # per trial
eval_every: 20000                    # intermediate evaluations: the pruner's checkpoints
eval_episodes: 64                    # deterministic episodes per evaluation; the last one is the objective
seed: 0                              # every trial trains with this seed (the sampler's is derived from it)
overrides: [task=explore, object=cube, algo=ppo, torch_threads=1]
pruner: {type: median, n_startup_trials: 4, n_warmup_steps: 20000}   # no pruning before 4 trials / 20k frames
space:
  algo.optimizer.lr: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  algo.anneal_lr: {type: categorical, choices: [true, false]}
  algo.loss.entropy_coeff: {type: float, low: 1.0e-4, high: 0.1, log: true}
  algo.epochs: {type: int, low: 3, high: 15}
  algo.minibatch_size: {type: categorical, choices: [256, 512, 1024]}
  algo.frames_per_batch: {type: categorical, choices: [2048, 4096, 8192]}
  env.num_envs: {type: categorical, choices: [16, 32, 64]}
  algo.gae.gamma: {type: float, low: 0.95, high: 0.995}
  algo.gae.lmbda: {type: float, low: 0.8, high: 0.99}
  algo.loss.clip_epsilon: {type: float, low: 0.1, high: 0.3}
  algo.hidden_sizes: {type: categorical, choices: ["[256,256]", "[128,128]", "[512,256]"]}
  env.obs_norm: {type: categorical, choices: [true, false]}
  synergy: {type: categorical, choices: [adhoc, full20, human]}

# PPO on rotate with the cube, from the goal-free spin stage (docs/tasks.md, rotate; docs/tuning.md).
# python -m recipes.tune tune=rotate_cube. The spin emerged only after ~500k frames in the one run so
# far (1.55 goals per episode at 1.2M): a trial is ~1 h on 2 cores, the study ~10 h (it resumes).
name: rotate_cube
direction: maximize                  # of the trained policy's goals per 1000-step episode (the thesis's task)
n_trials: 10
frames: 1228800                      # per trial: the spin stage's budget
eval_every: 409600                   # intermediate evaluations: the pruner's checkpoints
eval_episodes: 32                    # deterministic 1000-step episodes per evaluation; the last one is the objective
seed: 0
overrides: [task=rotate, object=cube, algo=ppo, torch_threads=1, task.options.weights.spin=1.0,
            task.options.weights.goal=0, task.options.weights.key_orientation=0, task.options.weights.drop=-100]
pruner: {type: median, n_startup_trials: 3, n_warmup_steps: 819200}   # the spin shows late: no pruning before 800k frames
space:
  algo.optimizer.lr: {type: float, low: 1.0e-4, high: 1.0e-3, log: true}
  algo.loss.entropy_coeff: {type: float, low: 1.0e-3, high: 0.1, log: true}
  algo.gae.gamma: {type: float, low: 0.95, high: 0.995}
  task.options.max_rate: {type: float, low: 0.5, high: 1.5}
  env.prev_action: {type: categorical, choices: [true, false]}
  env.joint_history: {type: categorical, choices: [1, 3]}
  env.touch: {type: categorical, choices: [continuous, boolean]}
  synergy: {type: categorical, choices: [adhoc, adhoc_wrist]}           # the wrist can level the palm
  task.options.weights.off_axis: {type: float, low: -1.0, high: 0.0}    # the tilt off the goal's axis

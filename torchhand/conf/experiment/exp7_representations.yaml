# @package _global_
# Not in the thesis: its open question (Table 4.10: the frozen code did worse than the state).
# Raw state against the forward model's code, frozen (the thesis), fine-tuned by the RL loss,
# trained with the forward-model loss beside it (auxiliary, the thesis's outlook) and with a
# self-predictive latent loss (BYOL/SPR style), on explore and lift for every object, all with the
# tuned recipes: explore with the explore study's (conf/algo/ppo_tuned_explore.yaml, recipes.train's
# explore default; three times the frames per second of the lift study's ppo_tuned, which the first
# explore runs used), lift with the lift study's (conf/algo/ppo_tuned.yaml). docs/representations.md.
# The state in the trainable modes' encoder is the raw observation (the encoder reads the named
# observations itself), so env.obs_norm normalizes only what the critic and latent+state read.
# The thesis's budgets are 1.5M (explore) and 700k (lift) frames per run: 30 runs per seed; on the
# project's 2-core machine budget=short (a tenth) is what fits (docs/experiment-7-representations.md says which was run).
# Lift uses a drop weight of -250 instead of eq. 3.5's -10: with all 20 actuators the tuned recipe
# otherwise learns to throw the egg off at once, which eq. 3.5 pays better than holding it on the
# palm (conf/experiment/lift_drop.yaml; docs/results-tuning.md); the thesis-settings variant
# (exp7_representations_thesis) keeps -10, under which its policies do not drop the egg.
plan:
  name: exp7_representations
  kind: runs
  description: "State vs the forward model's code (frozen, finetune, auxiliary, self_predictive) on explore and lift, every object, the tuned recipes."
  objects: [cube, egg, pen]
  # sample efficiency (report.md, plots/efficiency_<task>.png): frames until the training curve's
  # trailing mean first reaches these levels, about half of what the state baseline ends at. Lift
  # has one per object: at the short budget the cube's state runs end near 0.1 (the egg's 0.46),
  # and the pen is off the palm a quarter of the time under a random policy (0.26), so its level
  # sits between that and the 700k-frame tuned recipe's 0.51. Explore's 10: with the explore
  # study's recipe the state's training curve (stochastic policy) passes 7 within the first three
  # batches and ends the short budget near 10.5 on the cube, so 7 would not tell the runs apart
  efficiency: {lift: {cube: 0.1, egg: 0.2, pen: 0.35}, explore: 10.0}
  runs:
    explore_state: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true]
    explore_frozen: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=frozen]
    explore_finetune: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=finetune]
    explore_auxiliary: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=auxiliary]
    explore_self_predictive: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=self_predictive]
    # the trainable codes beside the (normalized) state, fm.inputs=latent+state: on the egg the state
    # alone beat every code-only variant, so the question is whether a code adds to the state
    explore_finetune_state: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=finetune, fm.inputs=latent+state]
    explore_auxiliary_state: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true, fm=on, fm.mode=auxiliary, fm.inputs=latent+state]
    lift_state: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, task.options.weights.drop=-250.0]
    lift_frozen: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=frozen, task.options.weights.drop=-250.0]
    lift_finetune: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=finetune, task.options.weights.drop=-250.0]
    lift_auxiliary: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=auxiliary, task.options.weights.drop=-250.0]
    lift_self_predictive: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=self_predictive, task.options.weights.drop=-250.0]
    lift_finetune_state: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=finetune, fm.inputs=latent+state, task.options.weights.drop=-250.0]
    lift_auxiliary_state: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=auxiliary, fm.inputs=latent+state, task.options.weights.drop=-250.0]
  eval_objects: []

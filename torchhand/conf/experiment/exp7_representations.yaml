# @package _global_
# Not in the thesis: its open question (Table 4.10: the frozen code did worse than the state).
# Raw state against the forward model's code, frozen (the thesis), fine-tuned by the RL loss,
# trained with the forward-model loss beside it (auxiliary, the thesis's outlook) and with a
# self-predictive latent loss (BYOL/SPR style), on explore and lift for every object, all with the
# tuned recipe (conf/algo/ppo_tuned.yaml and the settings its study chose). docs/representations.md.
# The thesis's budgets are 1.5M (explore) and 700k (lift) frames per run: 30 runs per seed; on the
# project's 2-core machine budget=short (a tenth) is what fits (docs/results.md says which was run).
plan:
  name: exp7_representations
  kind: runs
  description: "State vs the forward model's code (frozen, finetune, auxiliary, self_predictive) on explore and lift, every object, the tuned recipe."
  objects: [cube, egg, pen]
  runs:
    explore_state: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    explore_frozen: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=frozen]
    explore_finetune: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=finetune]
    explore_auxiliary: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=auxiliary]
    explore_self_predictive: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=self_predictive]
    lift_state: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    lift_frozen: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=frozen]
    lift_finetune: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=finetune]
    lift_auxiliary: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=auxiliary]
    lift_self_predictive: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, fm=on, fm.mode=self_predictive]
  eval_objects: []

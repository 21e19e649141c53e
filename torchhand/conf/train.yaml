# recipes.train's primary config (torchhand-train too): conf/config.yaml with the tuned recipe
# where it was measured better than the thesis's settings at the thesis's budget, seed for seed
# (explore and lift on the cube, lift on the egg; docs/results-tuning.md), the thesis's settings
# elsewhere. Each task's recipe is one file, conf/recipe/<task>.yaml, which torchhand.conf turns
# into `recipe_<task>` entries of the algo, synergy and env groups (and task_recipe/<task>), so a
# group picked on the command line (algo=ppo, synergy=human, env.num_envs=8) still wins. The experiments and recipes.tune compose conf/config.yaml: they
# reproduce the thesis as it was.
defaults:
  - config
  - optional task_recipe: ${task}   # a task's reward setting where its recipe needs one (lift)
  - override algo: recipe_${task}
  - override synergy: recipe_${task}
  - override env: recipe_${task}
  - _self_

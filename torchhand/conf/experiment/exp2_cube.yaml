# @package _global_
# Experiment 2 (Table 3.5; Tables 4.3, 4.4): the controller on the cube for every task.
defaults:
  - override /object: cube
plan:
  name: exp2_cube
  kind: runs
  description: "The controller (PPO, ad hoc synergies, relative control) on the cube for explore, rotate about z and x, and lift (thesis Tables 4.3, 4.4)."
  runs:
    explore: [task=explore]
    rotate_z: [task=rotate, task.options.axis=z]
    rotate_x: [task=rotate, task.options.axis=x]
    # not in the thesis: its rotate controller never learned; the same task with a dense
    # potential-based progress term (docs/tasks.md), the goal count still the metric
    rotate_z_shaped: [task=rotate, task.options.axis=z, task.options.weights.progress=10.0]
    lift: [task=lift]
    # not in the thesis: the tuned recipe (conf/algo/ppo_tuned.yaml and the settings its study chose)
    lift_tuned: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    # the same recipe with the thesis's learning-rate schedule (linear to 0 over the run): the study
    # chose a constant rate at 80k frames per trial, where annealing costs most; at 700k it may settle
    lift_tuned_anneal: [task=lift, algo=ppo_tuned, algo.anneal_lr=true, synergy=full20, env.num_envs=64, env.obs_norm=false]
    # the tuned recipe with a drop weight that outweighs a whole episode on the palm (-250, as
    # lift_drop.yaml on the egg): with all 20 actuators a policy can lift the cube and throw it,
    # which eq. 3.5's -10 pays better than holding it (lift_tuned_anneal seed 0 did: 13-step episodes)
    lift_tuned_drop: [task=lift, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false, task.options.weights.drop=-250.0]
    # the study's update rate (15 epochs of 256-frame minibatches per 2048 frames: 3x the thesis's
    # gradient steps per frame) on the thesis's 7 ad hoc synergies: the thesis's settings still rise
    # at 700k frames and the full20 recipe levels off by 300k (docs/results-tuning.md); does the
    # speed come from the updates and the consistency from the action space?
    lift_tuned_adhoc: [task=lift, algo=ppo_tuned, env.num_envs=64, env.obs_norm=false]
    # the thesis's settings (entropy 0.1, lr decay, ad hoc synergies) with the same 3x update rate
    lift_updates3x: [task=lift, algo.frames_per_batch=2048, algo.minibatch_size=256, algo.epochs=15]
    # the thesis's networks, batches and lr decay on all 20 actuators without the entropy bonus
    # (SB3's default): the peer comparison's setting (benchmarks/README.md), which rose to 0.65
    # off the palm in training by 373k frames, faster than both the thesis's settings and the
    # study's recipe, at the thesis settings' cost per frame (a third of ppo_tuned's updates)
    lift_full20: [task=lift, synergy=full20, algo.loss.entropy_coeff=0.0]
    # the same with lift_tuned_drop's drop weight (-250, outweighs a whole episode on the palm): with
    # all 20 actuators the egg can be thrown off the hand, which eq. 3.5's -10 pays (lift_full20 on the
    # egg: 8-step training episodes by 100k frames)
    lift_full20_drop: [task=lift, synergy=full20, algo.loss.entropy_coeff=0.0, task.options.weights.drop=-250.0]
    # the same recipe on explore, unchanged (the lift study's winner; is one set enough for both?)
    explore_tuned: [task=explore, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    # the explore study's winner (conf/tune/explore_cube.yaml, trial 10: 11.14 orientations at 80k
    # frames) at the thesis's budget: conf/algo/ppo_tuned_explore.yaml and the settings it chose
    explore_study: [task=explore, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true]
    # the shaped rotate task with the same recipe (the zoo's rotate-cube)
    rotate_z_tuned: [task=rotate, task.options.axis=z, task.options.weights.progress=10.0, algo=ppo_tuned, synergy=full20, env.num_envs=64, env.obs_norm=false]
    # the shaped rotate task with the explore study's recipe: the lift study's recipe (rotate_z_tuned)
    # dropped the cube and did worse than the thesis's settings; explore, like rotate, is about
    # turning the cube in the hand, so its recipe is the next candidate for rotate's default
    rotate_z_explore: [task=rotate, task.options.axis=z, task.options.weights.progress=10.0, algo=ppo_tuned_explore, synergy=full20, env.num_envs=16, env.obs_norm=true]
  compare: [[lift_tuned, lift], [lift_tuned_anneal, lift], [lift_tuned_drop, lift], [lift_tuned_adhoc, lift], [lift_updates3x, lift], [lift_full20, lift], [lift_full20_drop, lift], [explore_tuned, explore], [explore_study, explore], [explore_study, explore_tuned], [rotate_z_tuned, rotate_z_shaped], [rotate_z_explore, rotate_z_shaped]]   # probability of improvement, seed for seed (report.md)
  eval_objects: []

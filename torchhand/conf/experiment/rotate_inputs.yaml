# @package _global_
# Not in the thesis: the inputs and starts that the strongest rotation systems found to matter
# (docs/tasks.md), each measured once against the same baseline: the rotate recipe's goal-free spin
# stage (reward: the clipped turn rate about z, a -100 drop penalty, the thesis's goal terms off) on
# the cube, 1,228,800 frames per run (~30 minutes alone on one thread: the spin appears between
# ~600k and ~900k frames), evaluated on the thesis's task (1000 steps, goals 30-180 degrees, 15
# degrees tolerance):
#   python -m recipes.experiment experiment=rotate_inputs budget=paper seeds=[0] budgets.paper.eval_episodes=200 torch_threads=1
# (200 evaluation episodes: 1000 of 1000 steps each, the paper budget's count, take ~30 minutes per policy)
# budget=short runs a tenth of the frames (a smoke test of the plan, not a measurement).
defaults:
  - override /object: cube
plan:
  name: rotate_inputs
  kind: runs
  description: "Rotate about z on the cube, the goal-free spin stage for 1.23M frames, with one input or start option at a time: the previous action, 3 frames of joint angles, binary touch above 0.01 N, an actor without the object's pose and velocity (asymmetric actor-critic), random start headings about z."
  runs:
    spin: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
           task.options.weights.goal=0, task.options.weights.drop=-100]
    prev_action: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
                  task.options.weights.goal=0, task.options.weights.drop=-100, env.prev_action=true]
    joint_history3: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
                     task.options.weights.goal=0, task.options.weights.drop=-100, env.joint_history=3]
    touch_boolean: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
                    task.options.weights.goal=0, task.options.weights.drop=-100, env.touch=boolean,
                    env.touch_threshold=0.01]
    actor_proprio: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
                    task.options.weights.goal=0, task.options.weights.drop=-100,
                    "env.actor_obs=[touch,touch_prev,joint_pos,joint_vel,goal_quat]"]
    start_turn: [task=rotate, total_frames=1228800, task.options.weights.spin=1.0, task.options.weights.key_orientation=0,
                 task.options.weights.goal=0, task.options.weights.drop=-100, task.train_options.start_turn_axis=z]
  eval_objects: []

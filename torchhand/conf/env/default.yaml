control: delta                     # delta (thesis) or absolute
max_delta: 0.1
touch: continuous                  # continuous, boolean or log
touch_threshold: 0.0               # boolean touch reads 1 above this reading (0: any contact, the thesis; 0.01: Yin et al.'s)
prev_action: false                 # the last step's 20 targets in the state (applied_action)
joint_history: 1                   # steps of joint angles in the state (1: now, eq. 3.3; 3: HORA's)
actor_obs: null                    # entries of the state the actor alone reads (the critic: all of it), e.g. [touch,touch_prev,joint_pos,joint_vel,goal_quat]
backend: native                    # native (batched MuJoCo rollout) or gym (gymnasium-robotics)
num_envs: 32                       # hands stepped together by the native backend (gym: 1)
num_threads: null                  # rollout threads; null = one per core
obs_norm: true                     # running mean/std of the state (torchrl VecNormV2)
obs_norm_decay: 0.9999             # its moving average's decay per frame (~10,000 frames of memory: ~313 steps of 32 hands);
                                   # 1.0: every step weighs the same (no forgetting: a fine-tuning stage keeps its start's scale)

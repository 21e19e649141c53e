control: delta                     # delta (thesis) or absolute
max_delta: 0.1
touch: continuous                  # continuous, boolean or log
backend: gym
obs_norm: true                     # running mean/std of the state (torchrl VecNormV2)

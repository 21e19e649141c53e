# Thousands of hands on one GPU with the MuJoCo Warp backend (pip install torchhand[warp]):
#   python -m recipes.train env=warp_gpu device=cuda
# The PPO batch sizes that go with 4096 hands are in docs/scaling.md ("4096 hands and more"); no
# GPU figure was measured for this project yet (docs/scaling.md says which numbers exist).
defaults:
  - default
  - _self_
backend: warp                      # the hands as the worlds of one MuJoCo Warp batch
num_envs: 4096                     # worlds stepped together on the device
num_threads: null                  # the native backend's; unused by warp
device: ${device}                  # where the physics and the env's tensors live: the run's device (device=cuda)

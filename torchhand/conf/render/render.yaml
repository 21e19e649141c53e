# Videos of the hand: python -m recipes.render checkpoint=PATH object=egg episodes=3
# Needs an offscreen OpenGL: MUJOCO_GL=egl (default here; Debian: libegl1 libgl1-mesa-dri) or osmesa (libosmesa6).
checkpoint: null        # a training checkpoint or zoo:<name>; a list [A,B,C] renders them side by side; null = a random policy on `task`
task: lift              # only for the random policy (a checkpoint brings its own)
object: null            # default: the checkpoint's object (random policy: cube)
episodes: 3
max_steps: 1000         # per episode, at most (episodes also end at the task's own limit or a drop)
width: 480
height: 360
camera: null            # a camera of the model; null = a free camera aimed at the object
metric: true            # caption each frame (bottom left) with the task's metric so far, e.g. goals per episode: 3
fps: 25                 # the env steps at 25 Hz (20 substeps of 2 ms)
mp4: true               # write an MP4
gif: true               # also write a GIF
gif_stride: 2           # every n-th frame in the GIF (smaller file)
name: null              # file name stem; default <task>_<object>, joined by + for several checkpoints
out: null               # default: <run>/videos next to the checkpoint (random policy: ./videos)
seed: 0
torch_threads: ${oc.decode:${oc.env:TORCHHAND_TORCH_THREADS,null}}  # torch threads; null = every core (default: $TORCHHAND_TORCH_THREADS)

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false

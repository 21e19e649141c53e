# (In conf/collection/, not conf/collect/: a group named collect would clash with the training key collect=true.)
# Record forward-model training data (thesis section 3.5): s_t, the action the physics received,
# the next touch and object pose, done, object, task, step.
# python -m recipes.collect out=data/explore objects=[cube,egg,pen] frames=100000
# Its own config root, so that task=explore and objects=[...] are plain values here.
task: explore                # the task whose episodes are played (ignored for a checkpoint: its own)
objects: [cube, egg, pen]    # one after the other, into one dataset
frames: 100000               # transitions per object
policy: random               # random (uniform delta actions), or a checkpoint path
synergy: adhoc               # the random policy's action space
touch: continuous            # touch readings: continuous, boolean or log (recorded in the metadata)
num_envs: 32                 # hands stepped together (native backend)
frames_per_batch: 4096
chunk_size: 65536            # rows per memory-mapped chunk: a kill loses at most the rows of one
out: data/transitions/${task}
seed: 0
progress: true

defaults:
  - _self_
  - override hydra/job_logging: stdout   # log to the console only: no <recipe>.log in the working directory

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false

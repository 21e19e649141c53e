# Its own config root (not conf/), so that object=pen is a value here, not the object group.
# python -m recipes.evaluate checkpoint=PATH object=pen episodes=100
checkpoint: ???        # a .pt file under a run's checkpoints/
object: null           # default: the object the policy was trained on
episodes: 100
seed: 0
torch_threads: ${oc.decode:${oc.env:TORCHHAND_TORCH_THREADS,null}}  # torch threads; null = every core (default: $TORCHHAND_TORCH_THREADS)
out: null              # default: the run directory's eval.json for its last.pt, eval_<name>.json for another checkpoint (other objects kept)
overwrite: false       # replace an evaluation of the same object with another episode count there

defaults:
  - _self_
  - override hydra/job_logging: stdout   # log to the console only: no <recipe>.log in the working directory

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false

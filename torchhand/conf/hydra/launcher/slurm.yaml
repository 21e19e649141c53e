# A Slurm cluster through hydra-submitit-launcher (pip install -e ".[slurm]"):
#   python -m recipes.train -m hydra/launcher=slurm hydra.launcher.partition=gpu seed=0,1,2,3
# Each run gets its own job; fields are submitit_slurm's (see its docs).
defaults:
  - submitit_slurm
  - _self_

timeout_min: 720
cpus_per_task: 4
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 16
nodes: 1
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

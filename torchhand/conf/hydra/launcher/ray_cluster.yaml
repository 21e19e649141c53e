# A Ray cluster through hydra-ray-launcher (pip install -e ".[ray]"). Start or join the cluster
# first (`ray start --head` / `ray start --address=...`), then:
#   python -m recipes.train -m hydra/launcher=ray_cluster seed=0,1,2,3
defaults:
  - ray
  - _self_

ray:
  init:
    address: auto
  remote:
    num_cpus: 4

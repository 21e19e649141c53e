# TQC (Kuznetsov et al. 2020, torchrl.objectives.TQCLoss): SAC with distributional critics whose
# pooled quantiles drop their top atoms in the target. The paper's 5 critics x 25 quantiles, 2
# dropped per critic (8 % of the atoms) cost ~2.5x SAC's critic update on 2 CPU cores; 2 critics
# x 25 quantiles with 2 dropped each drop the same 8 %. The rest as conf/algo/sac.yaml, with a
# replay buffer that holds episodes (SAC's thesis 10,000 is a tenth of one hand's 1000-step budget).
name: tqc
hidden_sizes: [256, 256]
frames_per_batch: 1024                # 32 steps of 32 hands
init_random_frames: 25600
utd_ratio: 0.25                       # gradient updates per collected frame (HER's 0.2; SAC's 1 is ~14 h per 2M frames here)
batch_size: 512
buffer_size: 200000                   # ~0.4 GB of 245-D transitions, allocated at the first batch
gamma: 0.99
her: null                          # hindsight relabelling of the goal (task=rotate): future, final or episode; null: off
her_ratio: 0.8                     # the share of each minibatch relabelled (HER's replay_k=4)
max_grad_norm: null
compile: false                        # not measured compiled (vmapped quantile critics)
critic:
  out_features: 25                    # quantiles per critic
  batch_renorm: null
loss:
  _target_: torchrl.objectives.TQCLoss
  _partial_: true
  num_qvalue_nets: 2
  top_quantiles_to_drop_per_net: 2
  alpha_init: 1.0
  delay_qvalue: true
target_update:
  _target_: torchrl.objectives.SoftUpdate
  _partial_: true
  eps: 0.995
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  foreach: true
  lr: 3.0e-4

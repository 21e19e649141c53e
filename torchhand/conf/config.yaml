# torchhand training config. One group per axis; see docs/configs.md.
defaults:
  - _self_             # first, so that the groups below (experiment, debug) override these keys
  - task: lift
  - object: cube
  - algo: ppo
  - fm: "off"          # quoted: unquoted on/off are YAML booleans
  - synergy: adhoc
  - env: default
  - logger: tensorboard
  - experiment: null   # thesis experiments (conf/experiment/*.yaml)
  - tune: null         # recipes.tune: an Optuna study (conf/tune/*.yaml)
  - debug: null        # debug=smoke shrinks everything for tests and quick looks
  - override hydra/launcher: basic
  - override hydra/job_logging: torchhand   # the run's report into <run_dir>/train.log as well

seed: 0
total_frames: ${task.total_frames}  # Table 4.3, per task
stop_frames: null                   # stop early at this many frames (checkpoint, then the evaluation) while PPO's learning
                                    # rate still anneals over total_frames; resume=true without it goes on to
                                    # total_frames (null: train to total_frames; rotate's spin stage: docs/tasks.md)
device: cpu
eval_episodes: 20                   # episodes per policy in the end-of-training evaluation
eval_every: 0                       # frames between intermediate evaluations logged as eval/metric (0: none)
eval_every_episodes: 32             # deterministic episodes per intermediate evaluation (one batch of hands)
keep_best: false                    # with eval_every: checkpoints/best.pt, the best intermediate evaluation's policy,
                                    # evaluated at the end into eval_best.json beside eval.json
max_skipped_updates: 50             # that many non-finite updates in a row stop the run (0: never stop)
eval:
  video: false                      # also render the trained policy: <run_dir>/videos + TensorBoard eval/video
  video_episodes: 1                 # (needs offscreen OpenGL: MUJOCO_GL=egl or osmesa, see recipes.render)
run_dir: ${hydra:runtime.output_dir}
checkpoint_every: 50000             # frames between periodic checkpoints (shrinks for short runs)
log_every: 1                        # collector batches between TensorBoard writes
resume: false                       # continue <run_dir>/checkpoints/last.pt
checkpoint: null                    # or continue this checkpoint (into its own run directory)
init_from: null                     # start a new run from this checkpoint's policy (curriculum)
init_widen: false                   # init_from a policy of fewer action inputs (adhoc -> adhoc_wrist): new inputs start at 0
progress: true                      # tqdm progress bar
collect: false                      # record the run's transitions in <run_dir>/transitions (forward-model data)
collector:                          # where experience is collected (docs/scaling.md)
  num_workers: 1                    # > 1: that many worker processes, each with its own batch of hands
  backend: process                  # process (this machine) or ray (a Ray cluster)
  sync: true                        # false: workers keep collecting during updates (overlap, stale weights; docs/scaling.md)
torch_threads: ${oc.decode:${oc.env:TORCHHAND_TORCH_THREADS,null}}  # for updates; null = every core (collection on native: 1)
# (default: the environment's TORCHHAND_TORCH_THREADS, else null: set it to 1 where several jobs share the cores)

# recipes.tune only (conf/tune/*.yaml; docs/tuning.md)
tune_dir: tune                      # <tune_dir>/<study>/study.db, trial_<k>/, best.yaml

# recipes.experiment only (conf/experiment/*.yaml; docs/experiments.md)
budget: paper                       # paper (the thesis's frame counts), short (a tenth), smoke (tests)
seeds: 4                            # the thesis ran 4
experiment_dir: experiments         # <experiment_dir>/<name>/<budget>/...
only: null                          # a list of run names of the experiment to run (default: all)
budgets:
  paper: {fraction: 1.0, eval_episodes: 1000, fm_max_epochs: 300}
  short: {fraction: 0.1, eval_episodes: 20, fm_max_epochs: 25}
  smoke: {frames: 2048, eval_episodes: 1, fm_max_epochs: 2, overrides: [debug=smoke]}

hydra:
  run:
    dir: outputs/${task.name}-${object.name}-${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [hydra.launcher.n_jobs, progress]

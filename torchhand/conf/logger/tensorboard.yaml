# TorchRL's TensorboardLogger, event files in the run directory: tensorboard --logdir <run_dir>
backend: tensorboard

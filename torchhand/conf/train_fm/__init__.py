"""Primary config of the torchhand-train-fm command (a package so Hydra finds it as pkg://torchhand.conf.train_fm)."""

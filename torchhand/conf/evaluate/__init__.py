"""Primary config of the torchhand-evaluate command (a package so Hydra finds it as pkg://torchhand.conf.evaluate)."""

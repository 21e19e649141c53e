"""Primary config of the torchhand-collect command (a package so Hydra finds it as pkg://torchhand.conf.collection)."""

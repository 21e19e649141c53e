"""Primary config of the torchhand-render command (a package so Hydra finds it as pkg://torchhand.conf.render)."""

# no logging (the run directory still gets checkpoints and eval.json)
backend: none

# TorchRL's CSVLogger: <run_dir>/csv/scalars/<name>.csv, one "step,value" row per write; no extra dependency
backend: csv

# TorchRL's MLFlowLogger (pip install "torchhand[mlflow]"): by default a local store in the run
# directory (<run_dir>/mlflow.db, artifacts in <run_dir>/mlartifacts; MLflow 3 refuses its old
# plain-file store): `mlflow ui --backend-store-uri sqlite:///<run_dir>/mlflow.db`. Or a server's URI.
backend: mlflow
tracking_uri: null   # null: sqlite:///<run_dir>/mlflow.db
experiment: null     # MLflow experiment name (null: <task>-<object>-<algo>-seed<seed>)

# MLflow: a local SQLite store under outputs/ (open it with: mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db)
# Every value is TrackingConfig's default (hexdesign/tracking/config.py).
defaults:
  - /schema/tracking/tracking@_here_
  - _self_

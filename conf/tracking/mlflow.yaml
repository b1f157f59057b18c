# MLflow: a local SQLite store under outputs/ (open it with: mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db)
defaults:
  - /schema/tracking/tracking@_here_
  - _self_

enabled: true
tracking_uri: sqlite:///outputs/mlflow.db
artifact_root: outputs/mlartifacts
experiment: hexdesign
export_onnx: false  # true: every tracked policy.pt also as policy.onnx

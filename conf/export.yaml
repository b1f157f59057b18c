# hexdesign-export run=<policy.pt | MLflow run id>: ONNX and C99 versions of a trained policy.
defaults:
  - export_schema
  - airframe: default
  - _self_

tracking_uri: sqlite:///outputs/mlflow.db
check_samples: 1000
tolerance: 1.0e-5           # largest |action difference| between torch and the ONNX or C export

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput

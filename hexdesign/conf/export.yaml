# hexdesign-export run=<policy.pt | MLflow run id>: ONNX and C99 versions of a trained policy.
defaults:
  - export_schema
  - airframe: default
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-export
    template: |-
      hexdesign-export: A trained policy as ONNX and dependency-free C99 for the onboard loop, checked against torch.

      Usage: hexdesign-export [group=option ...] [field=value ...]

      Groups it uses (group=option):
        airframe: ${hexdesign_options:airframe}

      Main fields:
        run=PATH|RUN_ID            a policy.pt file or the MLflow run id of an evaluated airframe
        tracking_uri=sqlite:///outputs/mlflow.db
        check_samples=1000         random observations on which ONNX and C are compared with torch
        tolerance=1e-5             the largest action difference accepted (beyond it: exit 1, nothing kept)

      Examples:
        hexdesign-export run=outputs/<run>/policy.pt

      Writes: policy.onnx, policy.h, policy.c, POLICY.md.
      Every field with its value: hexdesign-export [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

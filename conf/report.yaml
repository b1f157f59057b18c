# hexdesign-report compare_dir=<dir> | compare_run=<MLflow run id> [study_dir=<hexdesign-optimize run>]
defaults:
  - report_schema
  - _self_

title: hexdesign report

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput

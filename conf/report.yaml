# hexdesign-report compare_dir=<dir> | compare_run=<MLflow run id> [study_dir=<hexdesign-optimize run>]
defaults:
  - report_schema
  - _self_

title: hexdesign report

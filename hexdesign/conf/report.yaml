# hexdesign-report study_dir=<hexdesign-optimize run> | compare_dir=<dir> | compare_run=<MLflow run id> (a study and a comparison together too)
defaults:
  - report_schema
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-report
    template: |-
      hexdesign-report: One self-contained HTML page (and Markdown) of a design study, a comparison, or both.

      Usage: hexdesign-report [group=option ...] [field=value ...]

      Main fields:
        study_dir=DIR              a hexdesign-optimize run directory: the study's result, cost, best-so-far curve,
                                   best evaluations and best design (poses, render, envelope)
        compare_dir=DIR            a hexdesign-compare run directory ...
        compare_run=RUN_ID         ... or the MLflow run id of one (with tracking_uri=sqlite:///outputs/mlflow.db)
        title="hexdesign report"

      Examples:
        hexdesign-report study_dir=outputs/<optimize run>
        hexdesign-report compare_dir=outputs/<compare run> study_dir=outputs/<optimize run>

      Writes: report.html, report.md.
      Every field with its value: hexdesign-report [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

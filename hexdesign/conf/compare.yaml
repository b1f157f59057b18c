# hexdesign-compare compare=<preset>: the optimized airframe against the baselines (paper §IV).
defaults:
  - compare_schema@compare
  - compare: paper
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-compare
    template: |-
      hexdesign-compare: The optimized airframe against the baselines at matched arm length (the paper's section IV):
      repeated trainings, cross-task evaluation, sensitivity to harder tasks, action smoothing.

      Usage: hexdesign-compare [group=option ...] [field=value ...]

      Groups it uses (group=option):
        compare: ${hexdesign_options:compare}

      Main fields:
        compare=smoke              preset: smoke (CPU, minutes), paper (GPU) or randomization (GPU: trained with domain randomization)
        compare.optimized.study=NAME compare.optimized.storage=URL   the study's best feasible design ...
        compare.optimized.xi=[...]                                   ... or a fixed design vector
        compare.baselines=[planar,franchi]  compare.tasks=[task_b]  compare.variants=[default,smooth]
        compare.repeats=8          trainings per design, task and variant
        compare.batching=together  together: the designs of a (variant, task) train in one batch; per_design: one batch each
        compare.sim.device=cuda    every field of the preset sits under compare.

      Examples:
        hexdesign-compare compare=smoke
        hexdesign-compare compare=paper compare.optimized.study=paper_task_b

      Writes: summary.md, summary.csv, summary.json, results.csv, significance.csv, smoothing.csv (with variant smooth),
        designs.json, figures/ (PNG, plots also SVG), checkpoints/ (to resume), an MLflow run.
      Every field with its value: hexdesign-compare [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

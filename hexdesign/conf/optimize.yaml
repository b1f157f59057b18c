# hexdesign-optimize: search the design space for the airframe with the best learned task performance.
defaults:
  - optimize_schema
  - _self_
  - design: hex15
  - airframe: default
  - task: task_b
  - motor: first_order
  - sim: default
  - ppo: default
  - evaluation: quick
  - optimizer: bo_cmaes
  - objective: airframe
  - tracking: mlflow
  - experiment: null   # presets in hexdesign/conf/experiment/ (smoke, paper_task_a, paper_task_b, analytic)
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-optimize
    template: |-
      hexdesign-optimize: A persistent, resumable design study (BO then CMA-ES) over a design encoding: each candidate
      is trained and scored like hexdesign-evaluate; the reference design is scored once; tracked in MLflow.

      Usage: hexdesign-optimize [group=option ...] [field=value ...]

      Groups it uses (group=option):
        experiment: ${hexdesign_options:experiment}
        design:     ${hexdesign_options:design}
        airframe:   ${hexdesign_options:airframe}
        task:       ${hexdesign_options:task}
        motor:      ${hexdesign_options:motor}
        sim:        ${hexdesign_options:sim}
        ppo:        ${hexdesign_options:ppo}
        evaluation: ${hexdesign_options:evaluation}
        optimizer:  ${hexdesign_options:optimizer}
        objective:  ${hexdesign_options:objective}
        tracking:   ${hexdesign_options:tracking}
      Stage kinds (optimizer.stages[i].kind, plugins' included): ${hexdesign_stage_kinds:}

      Main fields:
        experiment=smoke           a preset of groups (a group given too replaces the preset's choice)
        optimizer.study_name=NAME optimizer.storage=sqlite:///outputs/NAME.db   where the study lives (rerun: resume)
        optimizer.batch_size=1     designs evaluated together in one simulation
        reference_design=planar    scored with the same protocol, printed beside the best
        tracking=none              without MLflow
        heartbeat_s=60             a worker silent for twice this is taken as dead; its trials are retried
        stop_after_s=0             this worker's time budget in s (0: none; a Slurm --time, a GPU lease): it pauses
                                   before a batch that would end past it; the same command resumes

      Examples:
        hexdesign-optimize experiment=smoke
        hexdesign-optimize experiment=paper_task_b evaluation=quick

      Writes: summary.json, history.csv, best_so_far.png, evaluations/, the study in optimizer.storage (and its halving
        checkpoints beside a SQLite file, <name>-checkpoints/), MLflow runs (artifacts in tracking.artifact_root).
      Every field with its value: hexdesign-optimize [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

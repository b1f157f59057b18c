# hexdesign-evaluate: train a controller for one airframe (sequential halving) and measure its task performance.
defaults:
  - evaluate_schema
  - design: planar
  - airframe: default
  - task: task_b
  - motor: first_order
  - sim: default
  - ppo: default
  - evaluation: paper
  - tracking: mlflow
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-evaluate
    template: |-
      hexdesign-evaluate: Train PPO controllers for one airframe (several seeds, sequential halving) and measure the
      task performance of the best learned policy.

      Usage: hexdesign-evaluate [group=option ...] [field=value ...]

      Groups it uses (group=option):
        design:     ${hexdesign_options:design}
        airframe:   ${hexdesign_options:airframe}
        task:       ${hexdesign_options:task}
        motor:      ${hexdesign_options:motor}
        sim:        ${hexdesign_options:sim}
        ppo:        ${hexdesign_options:ppo}
        evaluation: ${hexdesign_options:evaluation}
        tracking:   ${hexdesign_options:tracking}

      Main fields:
        evaluation=smoke           protocol: smoke (CPU, minutes), quick (GPU, ~1 min), paper (GPU, the paper's: the default)
        evaluation.seeds=8 evaluation.epochs=[800,800,3200] evaluation.keep=[6,4,1]   its fields (a preset changed so is
                                   named so in summary.json: "smoke (modified: epochs=[5, 5])", evaluation_modified)
        sim.device=cuda            cpu (the default) or cuda[:N]
        sim.cpu_threads=0          torch threads on the CPU: 0 = one per process, N = N (at most the usable cores)
        ppo.envs_per_seed=8192     parallel environments per training run
        baseline_episodes=1024     episodes of the untrained policy, measured for comparison
        tracking=none              without MLflow (default: a run in tracking.tracking_uri=sqlite:///outputs/mlflow.db)
        tracking.export_onnx=true  the policy also as an ONNX artifact

      Examples:
        hexdesign-evaluate design=planar evaluation=smoke
        hexdesign-evaluate design=planar task=task_b evaluation=paper sim.device=cuda

      Writes: summary.json, policy.pt, training_curves.png, training_curves.csv, render.png, envelope.png, an MLflow run,
      checkpoint.pt (at each halving stage's end: the same command with the same hydra.run.dir=<dir> after a kill
      continues from there, to the same result).
      Every field with its value: hexdesign-evaluate [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

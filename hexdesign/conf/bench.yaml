# hexdesign-bench: benchmarks against a reference measured in the same run (target=sim, train, repair, samplers, policy, batch, chaos, gain).
defaults:
  - bench_schema
  - task: task_b
  - motor: first_order
  - sim: default
  - airframe: default
  - ppo: default
  - evaluation: quick
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

evaluation:                # target=batch: the throughput ratio needs no full training (quick's 1,200
  epochs: [100]            # epochs make the sequential side alone ~30 minutes on a GPU)
  keep: [1]

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-bench
    template: |-
      hexdesign-bench: Throughput tables against a reference measured in the same run.

      Usage: hexdesign-bench [group=option ...] [field=value ...]

      Groups it uses (group=option):
        task:       ${hexdesign_options:task}
        motor:      ${hexdesign_options:motor}
        sim:        ${hexdesign_options:sim}
        airframe:   ${hexdesign_options:airframe}
        ppo:        ${hexdesign_options:ppo}
        evaluation: ${hexdesign_options:evaluation}

      Main fields:
        target=sim                 sim (warp vs torch eager), train, repair, samplers, policy, batch, chaos, gain
        device=cpu                 cpu or cuda
        sizes=[4096,65536,1048576] target=sim: environments (on a CPU give fewer: 'sizes=[4096]'); train_runs=[1,8,32]: target=train: runs together
        train_reference=true       target=train on CUDA: also time each row without CUDA graphs
        batch_q=8                  target=batch: designs in one simulation vs one after another
        gain_repeats=10            target=gain: studies per configuration (feasible_only x multi-fidelity, CPU; gain_sampler=gp or tpe)
        chaos_variant=stages       target=chaos: stages (sobol -> gp -> cmaes) or multifidelity (batches, pruners, rejections)

      Examples:
        hexdesign-bench target=repair
        hexdesign-bench target=sim 'sizes=[4096]'          # on a CPU
        hexdesign-bench target=sim device=cuda

      Writes: summary.json.
      Every field with its value: hexdesign-bench [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

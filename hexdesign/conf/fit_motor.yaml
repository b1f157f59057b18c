# hexdesign-fit-motor data=<log.csv>: the second-order rotor model (paper §V) fitted to a flight log.
defaults:
  - fit_motor_schema
  - airframe: default
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-fit-motor
    template: |-
      hexdesign-fit-motor: Fit the second-order rotor model (time constants, rate limit) to a logged flight (paper section V).

      Usage: hexdesign-fit-motor [group=option ...] [field=value ...]

      Groups it uses (group=option):
        airframe: ${hexdesign_options:airframe}

      Main fields:
        data=log.csv               CSV with time_s, motor, command_rps, measured_rps[, run]
        plot_series=4              series drawn in fit.png

      Examples:
        hexdesign-fit-motor data=flight_log.csv

      Writes: summary.json, fit.png, conf/motor/fitted.yaml.
      Every field with its value: hexdesign-fit-motor [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

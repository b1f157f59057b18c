# hexdesign-inspect: one airframe's geometry, mass properties and capabilities.
defaults:
  - inspect_schema
  - design: planar
  - airframe: default
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-inspect
    template: |-
      hexdesign-inspect: Decode a design vector (or take a baseline), repair it into a manufacturable airframe, weigh
      it, check that it can hover (and say why not) and draw its acceleration envelope.

      Usage: hexdesign-inspect [group=option ...] [field=value ...]

      Groups it uses (group=option):
        design:   ${hexdesign_options:design}
        airframe: ${hexdesign_options:airframe}

      Main fields:
        design.xi=[...]            design vector of an encoding, values in [0, 1] (hex15: 15, quad10: 10)
        design.r_m=0.16            a baseline's arm radius [m]; design.arm_length_m: its mean arm length [m]
        airframe.k_f=2.5e-5        thrust coefficient (airframe.* are the constants: cage, masses, propeller)
        repair_seed=0              seed of the repair's differential evolution
        envelope_directions=72     directions per plane in envelope.png

      Examples:
        hexdesign-inspect design=rajappa design.r_m=0.16
        hexdesign-inspect design=hex15 'design.xi=[0.5,0.5,0.5,0.5,0.5,0.2,0.5,0.5,0.6,0.1,0.7,0.3,0.5,0.4,0.9]'

      Writes: summary.json, render.png, envelope.png.
      Every field with its value: hexdesign-inspect [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

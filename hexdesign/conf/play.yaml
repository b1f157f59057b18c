# hexdesign-play policy=<policy.pt | MLflow run id>: the policy flown on a task, on the design and task it was trained on
# (its file's trained_on) unless design= or task= is given (hexdesign/apps/play.py; planar and task_b where it records none).
defaults:
  - play_schema
  - design: planar
  - airframe: default
  - task: task_b
  - motor: first_order
  - sim: default
  - _self_
  - override hydra/job_logging: hexdesign   # the job log holds the run's story (hexdesign/logs.py)

# every other field is PlayConfig's default (hexdesign/config.py)
sim:
  device: cpu

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput
  help:
    app_name: hexdesign-play
    template: |-
      hexdesign-play: Watch a trained policy fly: episode statistics, top and side views of several episodes with
      the gates, body attitude, rotor commands and speeds over time, and one episode animated with the airframe
      drawn as it is and its thrust arrows.

      Usage: hexdesign-play policy=PATH|RUN_ID [group=option ...] [field=value ...]

      Groups it uses (group=option):
        design:   ${hexdesign_options:design}
        airframe: ${hexdesign_options:airframe}
        task:     ${hexdesign_options:task}
        motor:    ${hexdesign_options:motor}
        sim:      ${hexdesign_options:sim}

      Main fields:
        policy=PATH|RUN_ID         a policy.pt (hexdesign-evaluate writes one) or the MLflow run id of an evaluated airframe
        design=NAME                the airframe flown; default: the one the policy was trained for (its file's trained_on),
                                   planar where it records none; an encoding needs its point: design=hex15 design.xi=[...]
        task=NAME                  the task flown; default: the one it was trained on, task_b where it records none
                                   (either given: flown so, with a warning when it is not the policy's; the output says which)
        tracking_uri=sqlite:///outputs/mlflow.db   where a run id is looked up
        episodes=4                 episodes flown, each from its own random start (seed=0)
        animation=auto             auto (MP4 through ffmpeg when installed, else GIF), mp4, gif or none
        animate_episode=0 fps=20 playback_speed=1.0 max_frames=200   the animated episode and its pace

      Examples:
        hexdesign-play policy=outputs/<run>/policy.pt               (the design and task it was trained on)
        hexdesign-play policy=<MLflow run id> task=task_a animation=gif   (another task: a test of robustness)
        hexdesign-play policy=outputs/<study>/evaluations/trial-0004/policy.pt design=hex15 design.xi=[...]

      Writes: summary.json, episodes.csv, paths.png, attitude.png, motors.png, episode.mp4 (or episode.gif).
      Each episode's ended_by (episodes.csv; counted in summary.json and the printed summary) names the rule that ended
      it: time_limit (task.episode_s flown), distance (flew off: 2.5 m, 0.5 + 2c at c = 1, past its closest approach
      to the next gate), tilt (past task.crash_tilt_deg) or non_finite (the state diverged); rules of one step: '+'.
      Every field with its value: hexdesign-play [overrides] --cfg job. Hydra's own flags: --hydra-help.
      Files go to the run directory: outputs/<date>/<time>, or hydra.run.dir=<dir>.

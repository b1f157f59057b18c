# hexdesign-compare compare=<preset>: the optimized airframe against the baselines (paper §IV).
defaults:
  - compare_schema@compare
  - compare: paper
  - _self_

hydra:
  callbacks:
    refuse_bad_input:  # checks the config before Hydra creates the run folder (hexdesign/apps/common.py)
      _target_: hexdesign.apps.common.RefuseBadInput

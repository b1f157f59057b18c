# @package _global_
# The README's main job: a complete BO -> CMA-ES study with real PPO evaluations on 2 CPU cores (8 minutes on
# the development machine of 2026-12-16, 22 on a slower one: README). Each evaluation trains two seeds on the
# smoke task and keeps the better; the planar reference is evaluated too. Only designs that can hover are
# proposed (optimizer.feasible_only): most random hex15 designs cannot, and are drawn again before any training.
# Only group choices (`override`): a group named on the command line (evaluation=quick, optimizer=tpe,
# ppo=smooth) replaces the preset's choice whole; the preset names the study and its storage.
defaults:
  - override /evaluation: smoke_study
  - override /task: smoke
  - override /ppo: smoke_study
  - override /optimizer: smoke     # its stages (hexdesign/conf/optimizer/smoke.yaml)

optimizer:
  study_name: smoke
  storage: sqlite:///outputs/smoke.db

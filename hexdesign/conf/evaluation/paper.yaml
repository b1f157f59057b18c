# The paper's protocol (§III-D/E): 8 seeds x 800 epochs -> best 6 +800 -> best 4 +3200 -> best one, 40,000 episodes.
# Every other value is EvaluationConfig's default (hexdesign/evaluation/config.py).
defaults:
  - /schema/evaluation/evaluation@_here_
  - _self_

name: paper

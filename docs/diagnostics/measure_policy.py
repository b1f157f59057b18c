"""Measure a saved policy.pt on the CPU simulator and plot one episode (top view): checks a GPU-trained
policy against the exact-math CPU kernels.

Usage (repo root): PYTHONPATH=. python docs/diagnostics/measure_policy.py <policy.pt or MLflow run id> <design> <task> <episodes> <out stem> [seed]
e.g.  ... docs/diagnostics/measure_policy.py outputs/run/policy.pt planar task_b 2048 /tmp/trajectory 10000
"""
import sys
from pathlib import Path

import torch

from hexdesign.design.build import build_airframe
from hexdesign.evaluation.halving import AirframeEvaluator
from hexdesign.evaluation.performance import deterministic_policy, record_trajectory
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim2real.export import load_policy_state
from hexdesign.viz.compare import plot_trajectories
from tests.conftest import compose_obj

path, design, task, episodes, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), Path(sys.argv[5])
seed = int(sys.argv[6]) if len(sys.argv) > 6 else 10_000  # the first halving stage's ranking seed
torch.set_num_threads(1)
c = compose_obj("evaluate", [f"design={design}", f"task={task}", "sim.device=cpu"])
af = build_airframe(c.design, c.airframe).airframe
ev = AirframeEvaluator(c.task, c.motor, c.sim, c.ppo, c.evaluation)
state = load_policy_state(path)  # a policy.pt or an MLflow run id, checked
model = ActorCritic.from_states([state])
st = ev.measure(af, model, 1, episodes, seed=seed)
print(f"task performance {float(st.task_performance[0]):.2f}, crossed {float(st.gates_crossed[0]):.2f}, "
      f"missed {float(st.gates_missed[0]):.3f}, crash rate {float(st.crash_rate[0]):.3f} ({episodes} episodes, seed {seed})")
tr = record_trajectory(ev._sim([af], 1, seed=3, training=False), deterministic_policy(model, state.get("obs_clip", 5.0)))
print(f"one episode: {len(tr['pos'])} steps, {int((tr['events'] > 0).sum())} crossed, {int((tr['events'] < 0).sum())} missed")
print("wrote", plot_trajectories({f"{design} ({Path(path).name}, seed {state.get('seed')})": tr}, c.task.gate_size_m, out))

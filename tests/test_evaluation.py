"""Task performance on scripted episodes, sequential halving, and a short learning signal on CPU."""

import numpy as np
import pytest
import torch

from hexdesign.design.build import build_airframe
from hexdesign.design.feasibility import hover_thrusts
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.evaluation.halving import AirframeEvaluator, halving_survivors
from hexdesign.evaluation.performance import EpisodeStats, run_episodes
from hexdesign.rl.ppo import BatchedPPO
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator
from tests.rlutil import tiny_cfg


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


def test_task_performance_is_crossed_minus_ten_times_missed_on_scripted_episodes(planar):
    task = TaskConfig(jump_probability=0.0, episode_s=1.0)
    sim = Simulator([planar], np.zeros(4, dtype=np.int64), task, MotorConfig(), SimConfig())
    speeds = [1.0, 2.0, 1.0, 3.0]
    ys = [0.0, 0.0, 0.6, 0.1]  # env 2 flies beside every gate: it misses them all
    for i, (v, y) in enumerate(zip(speeds, ys)):
        sim.pos[i] = torch.tensor([-0.31, y, 0.0])
        sim.vel[i] = torch.tensor([v, 0.0, 0.0])
    sim.omega.zero_()
    sim.quat[:] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    sim.gate_prev[:] = sim.pos
    sim.d_best[:] = torch.linalg.norm(sim.pos, dim=1)
    t = hover_thrusts(planar)
    sim.speed[:] = torch.tensor(np.sqrt(t / planar.k_f), dtype=torch.float32)
    act = sim.hover_actions(t[None])
    stats = run_episodes(sim, 2, lambda o: act.reshape(2, 2, 6), curriculum=0.0)
    # planes at x = 0, 0.25, 0.5, ... passed within 1 s from x = -0.31 at speed v (hover keeps the height)
    passed = [int(np.floor((-0.31 + v * 1.0) / 0.25)) + 1 for v in speeds]
    crossed = np.array([passed[0], passed[1], 0, passed[3]], float)
    missed = np.array([0, 0, passed[2], 0], float)
    perf = crossed - 10 * missed
    np.testing.assert_allclose(stats.task_performance.numpy(), [perf[:2].mean(), perf[2:].mean()])
    np.testing.assert_allclose(stats.gates_crossed.numpy(), [crossed[:2].mean(), crossed[2:].mean()])
    np.testing.assert_allclose(stats.gates_missed.numpy(), [0.0, missed[2:].mean()])


def test_halving_survivors_are_the_best_scores_in_order():
    assert halving_survivors([1.0, 5.0, 3.0, 5.0, -2.0], 3) == [1, 3, 2]
    assert halving_survivors([0.0, 0.0], 1) == [0]


@pytest.fixture
def training_seeds(monkeypatch):
    """{'seeds': the runs' seeds of the batch trained last}, kept current by a spy on train_epoch."""
    current = {"seeds": []}
    orig = BatchedPPO.train_epoch

    def spy(self):
        current["seeds"] = list(self.seeds)
        return orig(self)

    monkeypatch.setattr(BatchedPPO, "train_epoch", spy)
    return current


def test_sequential_halving_keeps_the_runs_ranked_best(planar, monkeypatch, training_seeds):
    cfg = tiny_cfg(envs_per_seed=8, horizon=2, minibatch_size=16, update_epochs=1)
    proto = EvaluationConfig(seeds=4, epochs=[1, 1, 1], keep=[3, 2, 1], ranking_episodes=2, final_episodes=3)
    ev = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), cfg, proto)
    # a fixed score per seed (seed 2 best, then 0, 3, 1), whatever the order of the runs in the batch
    score = {0: 5.0, 1: -1.0, 2: 9.0, 3: 2.0}
    calls = []

    def fake_measure(run_airframes, model, episodes, seed):
        runs = len(run_airframes)
        calls.append((runs, episodes))
        ranking = episodes == proto.ranking_episodes
        vals = torch.tensor([score[s] for s in current["seeds"]]) if ranking else torch.tensor([42.0])
        return EpisodeStats(vals, vals, vals * 0, vals * 0, episodes)

    current = training_seeds
    monkeypatch.setattr(ev, "measure_runs", fake_measure)
    res = ev.evaluate(planar)
    by_seed = {r["seed"]: r for r in res.seeds}
    assert by_seed[2]["kept"] and sum(r["kept"] for r in res.seeds) == 1
    assert len(by_seed[1]["task_performance"]) == 1  # dropped after stage 1
    assert len(by_seed[3]["task_performance"]) == 2  # dropped after stage 2
    assert len(by_seed[0]["task_performance"]) == 3 and len(by_seed[2]["task_performance"]) == 3
    assert by_seed[2]["epochs"] == 3 and by_seed[1]["epochs"] == 1
    assert res.task_performance == 42.0 and calls[-1] == (1, 3)
    t = res.timings_s  # the training time splits into rollout and update, over all three stages' trainers
    assert t["rollout"] > 0 and t["update"] > 0 and t["rollout"] + t["update"] <= t["training"]


def test_training_curves_are_means_over_each_logging_window(planar, monkeypatch):
    """A curve point is the mean of the epochs since the previous point, per run, restarting at each stage; each
    stage's last epochs make a point of their own."""
    proto = EvaluationConfig(seeds=2, epochs=[6, 4], keep=[1, 1], ranking_episodes=2, final_episodes=2, log_every=3)
    ev = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), tiny_cfg(envs_per_seed=8, horizon=2, minibatch_size=16), proto)

    def fake_epoch(self):
        self.epoch += 1
        value = torch.full((self.S,), float(self.epoch)) + torch.arange(self.S) * 100  # run r: epoch + 100 r
        return {k: value for k in ("reward", "crossed", "missed", "crashes", "gate_distance", "policy_loss", "value_loss", "kl")}

    monkeypatch.setattr(BatchedPPO, "train_epoch", fake_epoch)
    monkeypatch.setattr(ev, "measure_runs", lambda afs, model, episodes, seed: EpisodeStats(*[torch.zeros(len(afs))] * 4, episodes))
    res = ev.evaluate(planar)
    seed0 = [(pt["epoch"], pt["reward"]) for pt in res.curves["0"]]
    assert seed0 == [(3, 2.0), (6, 5.0), (9, 8.0), (10, 10.0)]  # means of 1-3, 4-6, 7-9, then the stage's last epoch alone
    assert [pt["crossed"] for pt in res.curves["1"]] == [102.0, 105.0]  # seed 1 trains in stage 1 only
    # a run shorter than log_every still has a curve: one point at each stage's end
    proto_short = EvaluationConfig(seeds=1, epochs=[2, 2], keep=[1, 1], ranking_episodes=2, final_episodes=2, log_every=5)
    short = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), tiny_cfg(envs_per_seed=8, horizon=2, minibatch_size=16), proto_short)
    monkeypatch.setattr(short, "measure_runs", lambda afs, model, episodes, seed: EpisodeStats(*[torch.zeros(len(afs))] * 4, episodes))
    assert [(pt["epoch"], pt["reward"], pt["stage"]) for pt in short.evaluate(planar).curves["0"]] == [(2, 1.5, 0), (4, 3.5, 1)]


def test_infeasible_airframe_scores_zero_without_training(design_of, constants, monkeypatch):
    d = design_of("planar")
    for m in d.motors:
        m.alpha_deg, m.gamma_deg = 90.0, m.phi_deg + 90.0
    af = build_airframe(d, constants).airframe
    monkeypatch.setattr(BatchedPPO, "__init__", lambda *a, **k: (_ for _ in ()).throw(AssertionError("trained")))
    res = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), tiny_cfg(), EvaluationConfig()).evaluate(af)
    assert res.task_performance == 0.0 and not res.hover_feasible and res.env_steps == 0


def test_short_training_shows_a_learning_signal_on_cpu(planar):
    cfg = tiny_cfg(envs_per_seed=512, horizon=16, minibatch_size=2048, update_epochs=4, hidden=[64, 64, 64], curriculum_start=1000)
    sim = Simulator([planar], np.zeros(512, dtype=np.int64), TaskConfig(gate_size_m=1.0), MotorConfig(), SimConfig(), seed=0)
    tr = BatchedPPO(sim, [0], cfg)
    rewards = [float(tr.train_epoch()["reward"][0]) for _ in range(40)]
    assert np.mean(rewards[-5:]) > np.mean(rewards[:5]) + 1.0, rewards


SCORES = {("planar", 0): 1.0, ("planar", 1): 3.0, ("planar", 2): 2.0, ("franchi", 0): 9.0, ("franchi", 1): 0.0, ("franchi", 2): 5.0}


@pytest.fixture
def scripted_evaluator(monkeypatch, training_seeds):
    """An evaluator of 3 seeds x [1, 1] epochs (keep 2, then 1) whose ranking scores are SCORES[(airframe, seed)]
    and whose final measurement is 100 + the run's index; `sims` lists the airframes of every simulation built."""
    cfg = tiny_cfg(envs_per_seed=8, horizon=2, minibatch_size=16, update_epochs=1)
    proto = EvaluationConfig(seeds=3, epochs=[1, 1], keep=[2, 1], ranking_episodes=2, final_episodes=3)
    ev = AirframeEvaluator(TaskConfig(), MotorConfig(), SimConfig(), cfg, proto)
    sims = []
    orig_sim = ev._sim

    def spy_sim(run_airframes, envs, seed, training):
        sims.append([a.name for a in run_airframes])
        return orig_sim(run_airframes, envs, seed, training)

    def fake_measure(run_airframes, model, episodes, seed):
        if episodes == proto.ranking_episodes:
            vals = torch.tensor([SCORES[(n, s)] for n, s in zip(sims[-1], training_seeds["seeds"])])
        else:
            vals = torch.arange(len(run_airframes), dtype=torch.float32) + 100
        return EpisodeStats(vals, vals, vals * 0, vals * 0, episodes)

    monkeypatch.setattr(ev, "_sim", spy_sim)
    monkeypatch.setattr(ev, "measure_runs", fake_measure)
    return ev, sims


def test_several_airframes_train_together_and_each_keeps_its_own_best(design_of, constants, scripted_evaluator):
    planar = build_airframe(design_of("planar"), constants).airframe
    franchi = build_airframe(design_of("franchi"), constants).airframe
    d = design_of("planar")
    for m in d.motors:
        m.alpha_deg, m.gamma_deg = 90.0, m.phi_deg + 90.0
    sideways = build_airframe(d, constants).airframe
    ev, sims = scripted_evaluator
    res = ev.evaluate_many([planar, sideways, franchi])
    assert sims[0] == ["planar"] * 3 + ["franchi"] * 3  # one simulation for both feasible airframes
    assert sims[1] == ["planar"] * 2 + ["franchi"] * 2  # each kept its best two
    assert not res[1].hover_feasible and res[1].task_performance == 0.0
    kept = lambda r: next(x["seed"] for x in r.seeds if x["kept"])
    assert kept(res[0]) == 1 and kept(res[2]) == 0
    assert res[0].task_performance == 100.0 and res[2].task_performance == 101.0
    assert res[0].policy["seed"] == 1 and res[2].policy["seed"] == 0


@pytest.mark.parametrize("field,kw", [("evaluation.seeds", dict(seeds=0, epochs=[1], keep=[1])),
                                      ("evaluation.keep", dict(seeds=2, epochs=[1, 1], keep=[3, 1])),
                                      ("evaluation.keep", dict(seeds=2, epochs=[1], keep=[1, 1]))])
def test_a_bad_protocol_names_its_field(field, kw):
    from hexdesign.errors import ConfigError

    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        EvaluationConfig(**kw).validate()


def test_a_design_stopped_at_a_boundary_stops_training_and_reports_its_best_run(design_of, constants, scripted_evaluator):
    """Multi-fidelity across designs: stop(j, epochs, score) at the boundary drops all of design j's runs."""
    planar = build_airframe(design_of("planar"), constants).airframe
    franchi = build_airframe(design_of("franchi"), constants).airframe
    ev, sims = scripted_evaluator
    asked = []
    res = ev.evaluate_many([planar, franchi], stop=lambda j, epochs, s: asked.append((j, epochs, s)) or j == 0)
    assert asked == [(0, 1, 3.0), (1, 1, 9.0)]  # once per design at the one boundary, in order, with its best run's score
    assert sims[1] == ["franchi"] * 2  # planar's runs stopped training
    assert res[0].pruned and res[0].task_performance == 3.0 and res[0].policy is None and res[0].run_epochs == 3
    assert not res[1].pruned and res[1].task_performance == 100.0 and res[1].run_epochs == 3 + 2

"""Gates, task distributions, initial states, episode length and crash rules of the simulator."""

import math

import numpy as np
import pytest
import torch

from hexdesign.design.build import build_airframe
from hexdesign.sim.config import TaskConfig
from tests.simutil import make_sim
from tests.test_sim_physics import hover, still


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


@pytest.mark.parametrize("y,expect", [(0.0, "cross"), (0.2499, "cross"), (0.25, "cross"), (-0.25, "cross"), (0.2502, "miss"), (-0.4, "miss")])
def test_scripted_passes_cross_or_miss_exactly_at_the_square(planar, y, expect):
    sim = make_sim([planar], 1, task=TaskConfig(jump_probability=0.0))
    still(sim, pos=(-0.35, y, 0.0), vel=(10.0, 0.0, 0.0))  # 0.1 m per step along x, straight at the gate plane
    sim.set_curriculum(50.0)
    act = hover(sim, planar)
    events = []
    for _ in range(4):
        sim.step(act)
        events.append(float(sim.gate_event[0]))
    crossed, missed = int(sim.crossed[0]), int(sim.missed[0])
    assert (crossed, missed) == ((1, 0) if expect == "cross" else (0, 1))
    assert sorted(events)[0 if expect == "miss" else -1] == (1.0 if expect == "cross" else -10.0)
    np.testing.assert_allclose(sim.gate[0].numpy(), [0.25, 0.0, 0.0], atol=1e-6)  # the next gate spawned
    np.testing.assert_allclose(sim.gate_prev[0].numpy(), [0.0, 0.0, 0.0], atol=1e-6)


def test_a_gate_passed_in_the_same_step_as_the_one_before_is_never_counted_and_ends_the_episode(planar):
    """At most one gate event per step: faster than spacing / dt (25 m/s on task B), the second gate plane
    crossed in a step is behind the drone, counts neither as crossed nor as missed, and flying on away
    from it is a distance crash (what the conventions promise for flight that fast)."""
    sim = make_sim([planar], 1, task=TaskConfig(jump_probability=0.0))
    still(sim, pos=(-0.05, 0.0, 0.0), vel=(40.0, 0.0, 0.0))  # 0.4 m per step: through x = 0 and x = 0.25 at once
    sim.set_curriculum(0.0)
    act = hover(sim, planar)
    events, ended = [], None
    for k in range(12):
        sim.step(act)
        events.append(float(sim.gate_event[0]))
        if sim.terminated[0]:
            ended = k
            break
    assert events[0] == 1.0 and all(e == 0.0 for e in events[1:])  # the first gate only, no miss
    assert ended is not None and ended <= 3  # dist > d_best + 0.5 after about 0.5 m more
    assert int(sim.steps[0]) == 0  # the crashed environment restarted


def test_task_b_jump_fraction_and_ranges_match_the_parameters(planar):
    sim = make_sim([planar], 1, task=TaskConfig())  # task B defaults: Pr = 0.05
    off = sim.sample_gate_offsets(200_000, seed=1).numpy()
    np.testing.assert_allclose(off[:, 0], 0.25)
    jump = np.abs(off[:, 1]) > 0
    frac = jump.mean()
    assert abs(frac - 0.05) < 4 * math.sqrt(0.05 * 0.95 / len(off))
    assert np.all((np.abs(off[jump, 1]) >= 0.5) & (np.abs(off[jump, 1]) <= 0.7))
    assert np.all(np.abs(off[jump, 2]) <= 0.1) and np.all(off[~jump, 1:] == 0)
    assert abs((off[jump, 1] > 0).mean() - 0.5) < 0.03  # both sides
    assert abs(np.abs(off[jump, 1]).mean() - 0.6) < 0.005 and abs(off[jump, 2].mean()) < 0.005


def test_task_a_offsets_are_uniform_in_the_lateral_range(planar):
    task = TaskConfig(name="task_a", gate_spacing_m=0.5, lateral_m=[-0.25, 0.25], jump_probability=0.0)
    off = make_sim([planar], 1, task=task).sample_gate_offsets(100_000).numpy()
    np.testing.assert_allclose(off[:, 0], 0.5)
    assert off[:, 1].min() >= -0.25 and off[:, 1].max() <= 0.25
    assert abs(off[:, 1].std() - 0.5 / math.sqrt(12)) < 0.002 and np.all(off[:, 2] == 0)


def test_initial_states_fall_in_the_papers_ranges(planar):
    sim = make_sim([planar], 20_000, seed=5)
    p, v, w, q = sim.pos.numpy(), sim.vel.numpy(), sim.omega.numpy(), sim.quat.numpy()
    assert p[:, 0].min() >= -1.0 and p[:, 0].max() <= -0.5 and np.abs(p[:, 1:]).max() <= 0.5
    assert np.abs(v).max() <= 0.2 and np.abs(w).max() <= math.radians(11.46) + 1e-6
    np.testing.assert_allclose(q[:, :2], 0.0, atol=1e-7)  # roll = pitch = 0
    yaw = 2 * np.arctan2(q[:, 2], q[:, 3])
    assert np.abs(yaw).max() <= math.radians(30) + 1e-5 and np.abs(yaw).max() > math.radians(29)
    np.testing.assert_allclose(sim.gate.numpy(), 0.0)
    assert p[:, 0].std() > 0.1 and len(np.unique(p[:, 1])) > 19_000


def test_episodes_end_at_500_steps(planar):
    sim = make_sim([planar], 3)
    still(sim, pos=(-0.8, 0.0, 0.0))
    act = hover(sim, planar)
    for k in range(1, 501):
        sim.step(act)
        if k < 500:
            assert not sim.done.any(), k
    assert sim.truncated.bool().all() and not sim.terminated.bool().any()
    assert (sim.steps == 0).all()  # and they started anew


def test_staggered_episodes_time_out_at_their_own_steps(planar):
    sim = make_sim([planar], 64)
    sim.stagger_episodes(seed=3)
    start = sim.steps.clone()
    assert start.min() >= 0 and start.max() < 500 and len(set(start.tolist())) > 32
    still(sim, pos=(-0.8, 0.0, 0.0))
    act = hover(sim, planar)
    first_end = torch.full((64,), -1)
    for k in range(1, 501):
        sim.step(act)
        first_end = torch.where(sim.truncated.bool() & (first_end < 0), torch.tensor(k), first_end)
    torch.testing.assert_close(first_end, 500 - start.long())  # each env's first episode ends at its own step


def test_each_crash_rule_fires_and_a_nan_ends_only_its_own_environment(planar):
    sim = make_sim([planar], 4)
    still(sim, pos=(-0.8, 0.0, 0.0))
    act = hover(sim, planar)
    sim.vel[0] = torch.tensor([-8.0, 0.0, 0.0])  # flies away from the gate: distance rule
    sim.quat[1] = torch.tensor([1.0, 0.0, 0.0, 0.0])  # upside down: orientation rule
    sim.pos[2] = torch.tensor([float("nan"), 0.0, 0.0])  # non-finite state
    term = np.zeros(4, bool)
    for _ in range(12):  # 0.5 m at 8 m/s: the distance rule fires after 7 steps
        sim.step(act)
        term |= sim.terminated.bool().numpy()
    assert term[0] and term[1] and term[2] and not term[3]
    assert int(sim.steps[0]) < 12 and int(sim.steps[3]) == 12  # env 0 crashed and restarted, env 3 flies on
    assert torch.isfinite(sim.obs).all() and torch.isfinite(sim.pos).all()


def test_each_ended_episode_names_the_rule_that_ended_it(planar):
    """ep_end: the distance, orientation and non-finite crash rules and the time limit, each its own bit (what
    `hexdesign-play` reports per episode); no other rule ends an episode (a clamped body rate flies on)."""
    from hexdesign.sim.state import END_DISTANCE, END_NON_FINITE, END_TILT, END_TIME_LIMIT, end_reason

    sim = make_sim([planar], 5, task=TaskConfig(episode_s=0.12))
    still(sim, pos=(-0.8, 0.0, 0.0))
    act = hover(sim, planar)
    sim.vel[0] = torch.tensor([-8.0, 0.0, 0.0])  # flies away from the gate
    sim.quat[1] = torch.tensor([1.0, 0.0, 0.0, 0.0])  # upside down
    sim.pos[2] = torch.tensor([float("nan"), 0.0, 0.0])
    sim.omega[4] = torch.tensor([0.0, 0.0, 1000.0])  # beyond sim.max_body_rate_rad_s: clamped, not ended
    end = np.zeros(5, int)
    for _ in range(12):  # 12 steps: the time limit
        sim.step(act)
        done = sim.done.numpy()
        end[done & (end == 0)] = sim.ep_end.numpy()[done & (end == 0)]
    assert end.tolist() == [END_DISTANCE, END_TILT, END_NON_FINITE, END_TIME_LIMIT, END_TIME_LIMIT], [end_reason(b) for b in end]
    assert [end_reason(b) for b in end[:3]] == ["distance", "tilt", "non_finite"] and end_reason(END_DISTANCE | END_TILT) == "distance+tilt"


def test_crash_penalty_weight_follows_c_crash_min(planar):
    for c_min, expect in [(1.0, -100.0), (0.0, 0.0)]:
        sim = make_sim([planar], 1, task=TaskConfig(c_crash_min=c_min))
        still(sim, pos=(-0.8, 0.0, 0.0))
        sim.quat[0] = torch.tensor([1.0, 0.0, 0.0, 0.0])
        sim.step(hover(sim, planar))
        assert bool(sim.terminated[0])
        r = float(sim.reward[0])
        assert r == pytest.approx(expect - 2 * (math.pi / 2) - 0.01 * math.pi, abs=0.2)

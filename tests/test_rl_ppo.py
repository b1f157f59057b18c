"""PPO pieces against direct computations and torchrl; batched runs against single runs."""

from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value.functional import generalized_advantage_estimate

from hexdesign.design.build import build_airframe
from tests.rlutil import slice_rollout, synthetic_rollout, tiny_cfg, tiny_trainer


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


def test_gae_with_truncation_matches_a_direct_recursion():
    rng = np.random.default_rng(0)
    T, g, lam = 12, 0.99, 0.9
    v, v_next, r = rng.normal(size=T), rng.normal(size=T), rng.normal(size=T)
    term = np.zeros(T, bool)
    done = np.zeros(T, bool)
    term[4] = done[4] = True  # crash: no bootstrap
    done[8] = True  # time-out: bootstrap with the value of the terminal state (v_next[8])
    adv = np.zeros(T)
    last = 0.0
    for t in reversed(range(T)):
        delta = r[t] + g * v_next[t] * (1 - term[t]) - v[t]
        last = delta + g * lam * (1 - done[t]) * last
        adv[t] = last
    f = lambda x: torch.tensor(x, dtype=torch.float64)[:, None]
    b = lambda x: torch.tensor(x)[:, None]
    a, ret = generalized_advantage_estimate(g, lam, f(v), f(v_next), f(r), b(done), b(term), time_dim=-2)
    np.testing.assert_allclose(a[:, 0].numpy(), adv, rtol=1e-6)
    np.testing.assert_allclose(ret[:, 0].numpy(), adv + v, rtol=1e-6)


def test_ppo_loss_matches_numpy_and_torchrl_clip_ppo_loss(planar):
    cfg = tiny_cfg(bounds_coef=0.0)
    tr = tiny_trainer(planar, [3], cfg)
    gen = torch.Generator().manual_seed(0)
    ro = synthetic_rollout(1, 16, 4, 6, gen)
    mb = {k: getattr(ro, k).reshape(1, 64, -1).squeeze(-1) if getattr(ro, k).dim() == 3 else getattr(ro, k).reshape(1, 64, -1)
          for k in ["obs", "actions", "log_prob", "mu", "value", "advantage", "returns"]}
    mb["log_std"] = ro.log_std.reshape(1, 1, 6)
    loss, stats = tr.loss(mb)

    # direct NumPy computation
    m = tr.model
    with torch.no_grad():
        mu = m.actor(mb["obs"])[0].double().numpy()
        v = m.critic(mb["obs"])[0, :, 0].double().numpy()
    ls = m.log_std.detach()[0, 0].double().numpy()
    a = mb["actions"][0].double().numpy()
    logp = (-0.5 * ((a - mu) / np.exp(ls)) ** 2 - ls - 0.5 * np.log(2 * np.pi)).sum(-1)
    ratio = np.exp(logp - mb["log_prob"][0].double().numpy())
    adv = mb["advantage"][0].double().numpy()
    pol = -np.mean(np.minimum(ratio * adv, np.clip(ratio, 0.8, 1.2) * adv))
    v_old, ret = mb["value"][0].double().numpy(), mb["returns"][0].double().numpy()
    v_clip = v_old + np.clip(v - v_old, -0.2, 0.2)
    val = np.mean(np.maximum((v - ret) ** 2, (v_clip - ret) ** 2))
    np.testing.assert_allclose(float(stats["policy_loss"][0]), pol, rtol=1e-5)
    np.testing.assert_allclose(float(stats["value_loss"][0]), val, rtol=1e-5)
    np.testing.assert_allclose(float(loss[0]), pol + 0.5 * cfg.value_coef * val, rtol=1e-5)

    # torchrl's ClipPPOLoss on the same single-run networks
    class Actor(nn.Module):
        def forward(self, obs):
            loc = m.actor(obs[None])[0]
            return loc, m.log_std[0].exp().expand_as(loc)

    class Critic(nn.Module):
        def forward(self, obs):
            return m.critic(obs[None])[0]

    actor = ProbabilisticActor(TensorDictModule(Actor(), ["observation"], ["loc", "scale"]), in_keys=["loc", "scale"],
                               distribution_class=IndependentNormal, return_log_prob=True)
    critic = ValueOperator(Critic(), in_keys=["observation"])
    ref = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_bonus=False, critic_coeff=0.5 * cfg.value_coef,
                      loss_critic_type="l2", clip_value=0.2, normalize_advantage=False)
    ref.set_keys(sample_log_prob="sample_log_prob")
    td = TensorDict({"observation": mb["obs"][0], "action": mb["actions"][0], "sample_log_prob": mb["log_prob"][0],
                     "advantage": mb["advantage"][0, :, None], "value_target": mb["returns"][0, :, None],
                     "state_value": mb["value"][0, :, None]}, batch_size=[64])
    out = ref(td)
    np.testing.assert_allclose(float(out["loss_objective"]), pol, rtol=1e-5)
    np.testing.assert_allclose(float(out["loss_critic"]), 0.5 * cfg.value_coef * val, rtol=1e-5)


def test_bounds_and_entropy_terms_match_numpy(planar):
    """The action-mean bounds loss (beyond +-1.1) and the Gaussian entropy bonus, against NumPy."""
    import dataclasses

    tr = tiny_trainer(planar, [2, 9], tiny_cfg(bounds_coef=0.0, entropy_coef=0.0))
    ro = synthetic_rollout(2, 16, 4, 6, torch.Generator().manual_seed(3))
    mb = {k: getattr(ro, k).reshape(2, 64, *getattr(ro, k).shape[3:]) for k in ["obs", "actions", "log_prob", "mu", "value", "advantage", "returns"]}
    mb["log_std"] = ro.log_std.reshape(2, 1, 6)
    with torch.no_grad():
        tr.model.actor.biases[-1].add_(torch.tensor([3.0, -3.0, 0.0, 1.5, -1.5, 0.2]))  # some means beyond the bounds
        tr.model.log_std.copy_(torch.linspace(-1.0, 0.5, 6).expand(2, 1, 6))
    plain, _ = tr.loss(mb)
    tr.cfg = dataclasses.replace(tr.cfg, bounds_coef=0.3, entropy_coef=0.01)
    both, _ = tr.loss(mb)
    with torch.no_grad():
        mu = tr.model.actor(mb["obs"]).double().numpy()
    ls = tr.model.log_std.detach()[:, 0].double().numpy()
    bounds = (np.maximum(mu - 1.1, 0) ** 2 + np.maximum(-1.1 - mu, 0) ** 2).sum(-1).mean(1)
    assert (bounds > 0).all()
    entropy = (ls + 0.5 * np.log(2 * np.pi * np.e)).sum(-1)
    np.testing.assert_allclose((both - plain).detach().double().numpy(), 0.3 * bounds - 0.01 * entropy, rtol=1e-4, atol=1e-6)


EVERY_TERM = dict(bounds_coef=0.3, entropy_coef=0.01, smooth_temporal_coef=0.2, smooth_spatial_coef=0.1, value_clip=0.05, clip=0.1)


def _minibatch_with_every_term(tr, S, gen):
    """A minibatch of S runs whose action means leave the bounds, whose values leave the clipping range and
    whose ratios leave the clip: every branch of every term is active."""
    ro = synthetic_rollout(S, 16, 4, 6, gen)
    mb = {k: getattr(ro, k).reshape(S, 64, *getattr(ro, k).shape[3:]) for k in ["obs", "actions", "log_prob", "mu", "value", "advantage", "returns"]}
    mb["next_obs"] = ro.obs.reshape(S, 64, -1) + 0.1 * torch.randn(S, 64, ro.obs.shape[-1], generator=gen)
    mb["log_std"] = ro.log_std.reshape(S, 1, 6)
    with torch.no_grad():
        tr.model.actor.biases[-1].add_(torch.tensor([3.0, -3.0, 0.0, 1.5, -1.5, 0.2]))
        tr.model.log_std.copy_(torch.linspace(-1.0, 0.5, 6).expand(S, 1, 6))
    return mb


def test_torchrl_clip_ppo_loss_over_stacked_runs_equals_the_native_loss_with_every_term(planar):
    """ppo.loss_impl=torchrl (ClipPPOLoss on the stacked runs, reduction none, averaged per run) against the
    hand-written loss (itself checked against NumPy above), 3 runs, with bounds, entropy, CAPS (temporal and
    spatial, the same perturbation) and value clipping on; and their gradients for every parameter."""
    S = 3
    native = tiny_trainer(planar, [4, 5, 6], tiny_cfg(**EVERY_TERM))
    via_torchrl = tiny_trainer(planar, [4, 5, 6], tiny_cfg(loss_impl="torchrl", **EVERY_TERM))
    mb = _minibatch_with_every_term(native, S, torch.Generator().manual_seed(8))
    _minibatch_with_every_term(via_torchrl, S, torch.Generator().manual_seed(8))
    results = []
    for tr in (native, via_torchrl):
        torch.manual_seed(0)  # the spatial CAPS term's perturbation
        loss, stats = tr.loss(mb)
        grads = torch.autograd.grad(loss.sum(), tr.flat.params)
        results.append((loss.detach(), stats, grads))
    (l0, s0, g0), (l1, s1, g1) = results
    assert l0.shape == (S,) and not torch.allclose(l0[0], l0[1])
    torch.testing.assert_close(l1, l0, rtol=1e-5, atol=1e-6)
    for k in s0:
        torch.testing.assert_close(s1[k], s0[k], rtol=1e-5, atol=1e-7)
    for a, b in zip(g1, g0):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
    # each term moves the loss, so the agreement covers it (the comparison is not vacuous): drop them one at a time
    for term in ("bounds_coef", "entropy_coef", "smooth_temporal_coef", "smooth_spatial_coef"):
        without = tiny_trainer(planar, [4, 5, 6], tiny_cfg(loss_impl="torchrl", **{**EVERY_TERM, term: 0.0}))
        _minibatch_with_every_term(without, S, torch.Generator().manual_seed(8))
        torch.manual_seed(0)
        assert not torch.allclose(without.loss(mb)[0], l1), term


def test_torchrl_loss_trains_the_runs_as_the_native_loss_does(planar):
    """Three updates of 3 runs with ppo.loss_impl=torchrl land on the native loss's weights and learning rates."""
    seeds = [11, 12, 13]
    cfg = dict(bounds_coef=0.3, entropy_coef=0.01, smooth_temporal_coef=0.2, smooth_spatial_coef=0.1)
    trainers = [tiny_trainer(planar, seeds, tiny_cfg(loss_impl=impl, **cfg)) for impl in ("native", "torchrl")]
    gen = torch.Generator().manual_seed(5)
    ro = synthetic_rollout(3, trainers[0].cfg.envs_per_seed, trainers[0].cfg.horizon, 6, gen)
    n = trainers[0].cfg.envs_per_seed * trainers[0].cfg.horizon
    perms = torch.stack([torch.stack([torch.randperm(n, generator=gen) for _ in seeds]) for _ in range(trainers[0].cfg.update_epochs)])
    for tr in trainers:
        for _ in range(3):
            tr.update(ro, perms)
    for pa, pb in zip(*(tr.model.parameters() for tr in trainers)):
        torch.testing.assert_close(pb, pa, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(trainers[1].lr, trainers[0].lr, rtol=1e-5, atol=0)


# inductor compiles on the CPU in a minute or two each: the native loss in CI, the other two with -m slow (and on the GPU)
@pytest.mark.parametrize("loss_impl,mode", [("native", "default"), pytest.param("torchrl", "default", marks=pytest.mark.slow),
                                            pytest.param("native", "max-autotune-no-cudagraphs", marks=pytest.mark.slow)])
def test_a_compiled_loss_trains_the_runs_as_the_eager_loss_does(planar, loss_impl, mode):
    """ppo.compile_loss=true (torch.compile of the minibatch loss, forward and backward through inductor) lands
    on the eager loss's weights and learning rates after two updates of 2 runs."""
    seeds = [3, 4]
    kw = dict(bounds_coef=0.3, smooth_temporal_coef=0.2, loss_impl=loss_impl)
    trainers = [tiny_trainer(planar, seeds, tiny_cfg(compile_loss=c, compile_mode=mode if c else "default", **kw)) for c in (False, True)]
    gen = torch.Generator().manual_seed(2)
    ro = synthetic_rollout(2, trainers[0].cfg.envs_per_seed, trainers[0].cfg.horizon, 6, gen)
    for tr in trainers:
        for _ in range(2):
            tr.update(ro, torch.arange(64).expand(trainers[0].cfg.update_epochs, 2, 64).flip(-1).contiguous())
    for pa, pb in zip(*(tr.model.parameters() for tr in trainers)):
        torch.testing.assert_close(pb, pa, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(trainers[1].lr, trainers[0].lr, rtol=1e-5, atol=0)
    assert trainers[1]._minibatch_loss is not trainers[1].loss  # the compiled path really ran


def test_loss_impl_refuses_an_unknown_name():
    from hexdesign.errors import ConfigError
    from hexdesign.rl.config import PPOConfig

    with pytest.raises(ConfigError, match="ppo.loss_impl.*'clipppo'"):
        PPOConfig(loss_impl="clipppo").validate()


@pytest.mark.parametrize("variant", ["plain", "caps", "kl_per_epoch", "foreach_adam"])
def test_a_run_updated_inside_the_batch_equals_the_same_run_alone(planar, variant):
    kw = {"plain": {}, "caps": dict(smooth_temporal_coef=0.3, smooth_spatial_coef=0.2), "kl_per_epoch": dict(kl_schedule="epoch"),
          "foreach_adam": dict(fused_adam=False)}[variant]
    cfg = tiny_cfg(**kw)
    seeds = [11, 12, 13]
    batch = tiny_trainer(planar, seeds, cfg)
    gen = torch.Generator().manual_seed(5)
    ro = synthetic_rollout(3, cfg.envs_per_seed, cfg.horizon, 6, gen)
    n = cfg.envs_per_seed * cfg.horizon
    perms = torch.stack([torch.stack([torch.randperm(n, generator=gen) for _ in seeds]) for _ in range(cfg.update_epochs)])
    for _ in range(3):  # several updates: Adam moments and adapted learning rates carry over
        batch.update(ro, perms)
    for r, s in enumerate(seeds):
        alone = tiny_trainer(planar, [s], cfg)
        for _ in range(3):
            alone.update(slice_rollout(ro, r), perms[:, r:r + 1])
        for pb, pa in zip(batch.model.parameters(), alone.model.parameters()):
            np.testing.assert_allclose(pb.detach()[r].numpy(), pa.detach()[0].numpy(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(batch.lr[r].item(), alone.lr[0].item(), rtol=1e-6)
        np.testing.assert_allclose(batch.model.obs_norm.mean[r].numpy(), alone.model.obs_norm.mean[0].numpy(), rtol=1e-6)
    # and the runs really differ from each other (the comparison is not vacuous)
    p = next(batch.model.parameters()).detach()
    assert not torch.allclose(p[0], p[1])


def test_initial_weights_depend_on_the_seed_not_the_position(planar):
    cfg = tiny_cfg()
    a, b = tiny_trainer(planar, [7, 8], cfg), tiny_trainer(planar, [8], cfg)
    for pa, pb in zip(a.model.parameters(), b.model.parameters()):
        torch.testing.assert_close(pa[1], pb[0])


def test_selecting_runs_keeps_their_weights_optimizer_state_and_lr(planar):
    cfg = tiny_cfg()
    tr = tiny_trainer(planar, [1, 2, 3], cfg)
    ro = synthetic_rollout(3, cfg.envs_per_seed, cfg.horizon, 6, torch.Generator().manual_seed(0))
    tr.update(ro)
    sub = tr.select([2, 0], tiny_trainer(planar, [0, 0], cfg).sim)
    assert sub.seeds == [3, 1]
    for p_old, p_new in zip(tr.model.parameters(), sub.model.parameters()):
        torch.testing.assert_close(p_new[0], p_old[2])
    old, new = tr.optim.state[tr.flat.param], sub.optim.state[sub.flat.param]
    for key in ("exp_avg", "exp_avg_sq"):
        torch.testing.assert_close(old[key][[2, 0]], new[key])
    torch.testing.assert_close(old["step"], new["step"])
    torch.testing.assert_close(sub.lr, tr.lr[[2, 0]])


def test_flat_buffers_take_the_gradients_and_step_like_per_parameter_clipping_and_adam(planar):
    """Reference: each parameter on its own, its gradient from autograd, the norm clipped per run over all
    parameters, torch's Adam per parameter, then each run's learning rate applied to its step."""
    import copy

    cfg = tiny_cfg(max_grad_norm=0.05)
    tr = tiny_trainer(planar, [4, 5, 6], cfg)
    tr.lr = torch.tensor([1e-3, 3e-4, 1e-2])
    ref = copy.deepcopy(tr.model)
    ref_params = list(ref.parameters())
    for p in ref_params:
        p.data = p.data.clone()  # independent storage
    ref_opt = torch.optim.Adam(ref_params, lr=1.0, eps=1e-8)
    obs = torch.randn(3, 32, 15, generator=torch.Generator().manual_seed(1))
    for i in range(4):
        loss = tr.model.actor(obs).square().sum() + tr.model.critic(obs).sum() + tr.model.log_std.sum()
        if i % 2:  # the trainer's way: autograd.grad's gradients copied in at once
            tr.flat.set_grads(torch.autograd.grad(loss, tr.flat.params))
        else:  # backward() accumulating into the flat buffer's views
            tr.flat.zero_grad()
            loss.backward()
        tr.flat.check_views()
        ref_opt.zero_grad()
        (ref.actor(obs).square().sum() + ref.critic(obs).sum() + ref.log_std.sum()).backward()
        for p, q in zip(tr.model.parameters(), ref_params):
            torch.testing.assert_close(p.grad, q.grad)
        tr._clip_and_step()
        with torch.no_grad():
            norm = sum(q.grad.reshape(3, -1).square().sum(1) for q in ref_params).sqrt()
            assert (norm > cfg.max_grad_norm).all()  # the clipping is exercised
            before = [q.detach().clone() for q in ref_params]
            for q in ref_params:
                q.grad.mul_((cfg.max_grad_norm / (norm + 1e-6)).clamp(max=1.0).view(-1, *[1] * (q.dim() - 1)))
            ref_opt.step()
            for q, b in zip(ref_params, before):
                q.copy_(b + tr.lr.view(-1, *[1] * (q.dim() - 1)) * (q - b))
        for p, q in zip(tr.model.parameters(), ref_params):
            torch.testing.assert_close(p.detach(), q.detach(), rtol=1e-5, atol=1e-7)
    assert not torch.allclose(before[0], ref_params[0])  # the parameters moved


def test_moving_a_flattened_model_is_detected(planar):
    tr = tiny_trainer(planar, [1], tiny_cfg())
    tr.model.double()
    with pytest.raises(RuntimeError, match="flat buffers"):
        tr.flat.check_views()


@pytest.mark.parametrize("chunk", [0, 4, 5])
def test_chunked_weight_gradient_equals_autograd_of_baddbmm(chunk):
    from hexdesign.rl.networks import StackedMLP

    g = torch.Generator().manual_seed(0)
    mlp = StackedMLP(3, [5, 7, 2], g, grad_chunk=chunk).double()
    x = torch.randn(3, 20, 5, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x, *p: mlp(x), (x, *mlp.parameters()))
    ref = x
    for i, (w, b) in enumerate(zip(mlp.weights, mlp.biases)):
        ref = torch.baddbmm(b, ref, w)
        ref = torch.tanh(ref) if i == 0 else ref
    gr = torch.autograd.grad(ref.square().sum(), list(mlp.parameters()))
    gm = torch.autograd.grad(mlp(x).square().sum(), list(mlp.parameters()))
    for a, b in zip(gr, gm):
        torch.testing.assert_close(a, b)


@pytest.mark.parametrize("min_weight", [0.0, 0.3])
def test_running_norm_matches_weighted_statistics_of_all_batches(min_weight):
    """All-time statistics (min_weight 0) or a moving average: both equal NumPy's weighted mean and
    variance of every sample seen, each batch weighted as the update rule says it should be."""
    from hexdesign.rl.networks import RunningNorm

    rng = np.random.default_rng(0)
    batches = [rng.normal(loc=3.0 * k, scale=1.0 + k, size=(1, 50 + 10 * k, 2)) for k in range(5)]
    norm = RunningNorm(1, 2, eps=0.0)
    norm.count.fill_(0.0)
    weights, count = [], 0
    for x in batches:
        b = x.shape[1]
        w = max(b / (count + b), min_weight) if count else 1.0
        weights = [v * (1 - w) for v in weights] + [w]
        count += b
        norm.update(torch.as_tensor(x, dtype=torch.float64).float(), min_weight if count > b else 0.0)
    samples = np.concatenate([x[0] for x in batches])
    per_sample = np.concatenate([np.full(x.shape[1], wb / x.shape[1]) for x, wb in zip(batches, weights)])
    mean = np.average(samples, axis=0, weights=per_sample)
    var = np.average((samples - mean) ** 2, axis=0, weights=per_sample)
    np.testing.assert_allclose(norm.mean[0, 0].numpy(), mean, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(norm.var[0, 0].numpy(), var, rtol=1e-5)


def test_rollout_stats_count_gate_events_and_crashes_per_episode_length():
    from hexdesign.rl.ppo import rollout_stats

    ro = synthetic_rollout(2, 4, 5, 6, torch.Generator().manual_seed(0))  # 20 steps per run
    ro.gate_event[0, 0, 1] = 1.0
    ro.gate_event[0, 2, 3] = 1.0
    ro.gate_event[0, 3, 4] = -10.0
    ro.terminated[1, 1, 2] = True
    ro.raw_obs[..., :3] = torch.tensor([0.3, 0.4, 0.0])  # distance 0.5 everywhere
    st = rollout_stats(ro, episode_steps=100)  # 20 steps are a fifth of an episode
    assert st["crossed"].tolist() == [10.0, 0.0] and st["missed"].tolist() == [5.0, 0.0]
    assert st["crashes"].tolist() == [0.0, 5.0]
    torch.testing.assert_close(st["gate_distance"], torch.full((2,), 0.5))
    torch.testing.assert_close(st["reward"], ro.reward.mean((1, 2)))


@pytest.mark.parametrize("preset", sorted(p.stem for p in (Path(__file__).parents[1] / "hexdesign" / "conf" / "ppo").glob("*.yaml")))
def test_every_ppo_preset_composes_and_validates(preset):
    from tests.conftest import compose_obj

    cfg = compose_obj("evaluate", ["design=planar", f"ppo={preset}"]).ppo
    cfg.validate()
    if preset == "default":
        assert (cfg.curriculum(299), cfg.curriculum(900), cfg.curriculum(1500)) == (0.0, 0.5, 1.0)
    if preset == "design":  # DESIGN.md §8's literal curriculum and all-time value statistics
        assert (cfg.curriculum(100), cfg.curriculum(300), cfg.curriculum(500), cfg.value_norm_ema) == (0.0, 0.5, 1.0, 0.0)


def test_the_ppo_dataclass_defaults_are_the_default_preset():
    """Configs mirror the code: PPOConfig() and hexdesign/conf/ppo/default.yaml are the same settings."""
    from hexdesign.rl.config import PPOConfig
    from tests.conftest import compose_obj

    assert compose_obj("evaluate", ["design=planar", "ppo=default"]).ppo == PPOConfig()


def test_preserving_value_normalization_keeps_the_critics_predictions():
    """PopArt: after a normalizer update that moves mean and scale a lot, the denormalized critic output
    is what it was; without preserving, it moves."""
    from hexdesign.rl.networks import ActorCritic

    m = ActorCritic(2, 15, 6, [16, 16], seed=1)
    obs = torch.randn(2, 64, 15, generator=torch.Generator().manual_seed(0))
    returns = 50.0 + 30.0 * torch.randn(2, 500, 1, generator=torch.Generator().manual_seed(1))
    denorm = lambda: m.value_norm.denormalize(m.critic(obs))
    before = denorm().detach()
    m.update_value_norm(returns, min_weight=0.5, preserve_outputs=True)
    torch.testing.assert_close(denorm().detach(), before, rtol=1e-5, atol=1e-4)
    m.update_value_norm(-returns, min_weight=0.5, preserve_outputs=False)
    assert (denorm().detach() - before).abs().max() > 1.0


def test_phase_timer_collects_each_span_once():
    import time

    from hexdesign.rl.timing import PhaseTimer

    timer = PhaseTimer(torch.device("cpu"))
    a = timer.mark()
    time.sleep(0.02)
    b = timer.mark()
    timer.add("rollout", a, b)
    timer.add("rollout", b, b)
    first = timer.collect()
    assert 0.015 < first["rollout"] < 0.5 and timer.collect() == {}


def test_stagger_episodes_option_puts_the_training_episodes_out_of_phase(design_of, constants):
    from hexdesign.rl.ppo import BatchedPPO
    from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
    from hexdesign.sim.simulator import Simulator

    af = build_airframe(design_of("planar"), constants).airframe
    spread = []
    for stagger in (False, True):
        sim = Simulator([af], np.zeros(2 * 32, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig())
        sim.reset(0)
        BatchedPPO(sim, [0, 1], tiny_cfg(envs_per_seed=32, horizon=2, minibatch_size=32, stagger_episodes=stagger))
        spread.append(len(set(sim.steps.tolist())))
    assert spread[0] == 1 and spread[1] > 16


def test_a_rollout_capture_that_fails_warns_and_runs_the_steps_eagerly(planar, monkeypatch):
    """The fallback path (e.g. a warp build that cannot join torch's capture), exercised on the CPU by
    pretending to capture: the second rollout warns, then every rollout matches a trainer that never tried."""
    cfg = tiny_cfg()
    tried, plain = tiny_trainer(planar, [3, 4], cfg), tiny_trainer(planar, [3, 4], cfg)
    tried._rollout.enabled = True

    class FailingCapture:
        def __init__(self, graph):
            pass

        def __enter__(self):
            raise RuntimeError("operation not permitted when stream is capturing")

        def __exit__(self, *exc):
            return False

    class Generator:  # torch's CUDA generator: a failed capture must put its state from before the capture back
        def __init__(self):
            self.state, self.restored = "before", []

        def clone_state(self):
            return self.state

        def graphsafe_set_state(self, state):
            self.restored.append(state)

    generator = Generator()
    monkeypatch.setattr(torch.cuda, "CUDAGraph", lambda: None)
    monkeypatch.setattr(torch.cuda, "graph", FailingCapture)
    monkeypatch.setattr(torch.cuda, "default_generators", (generator,))
    for epoch in range(3):
        if epoch == 1:
            with pytest.warns(UserWarning, match="rollout CUDA-graph capture failed"):
                a = tried.rollout()
        else:
            a = tried.rollout()
        b = plain.rollout()
        torch.testing.assert_close(a.actions, b.actions)
        torch.testing.assert_close(a.reward, b.reward)
    assert not tried._rollout.enabled and tried._rollout.graph is None and generator.restored == ["before"]


def test_minibatch_orders_are_permutations_drawn_from_each_runs_own_generator(planar):
    cfg = tiny_cfg(update_epochs=3)
    batch, alone = tiny_trainer(planar, [11, 12, 13], cfg), tiny_trainer(planar, [12], cfg)
    pb, pa = batch._permutations(), alone._permutations()
    n = cfg.envs_per_seed * cfg.horizon
    assert pb.shape == (3, 3, n)
    torch.testing.assert_close(pb[:, 1], pa[:, 0])  # the run's order does not depend on its batch
    assert (pb.sort(-1).values == torch.arange(n)).all()  # every pass of every run visits each sample once
    assert not torch.equal(pb[0, 0], pb[1, 0]) and not torch.equal(pb[0, 0], pb[0, 2])  # passes and runs differ


def test_graphed_call_warms_up_captures_once_then_replays(monkeypatch):
    """The one capture wrapper of both phases, on the CPU with a stand-in graph: call 1 eager, call 2 runs the
    function inside the capture and replays it, later calls only replay and return the captured outputs."""
    from hexdesign.rl.graphed import GraphedCall

    replays, runs = [], []

    class FakeGraph:
        def replay(self):
            replays.append(1)

    class Capture:
        def __init__(self, graph):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(torch.cuda, "CUDAGraph", FakeGraph)
    monkeypatch.setattr(torch.cuda, "graph", Capture)
    fn = lambda: runs.append(1) or torch.tensor([float(len(runs))])
    graphed = GraphedCall(fn, enabled=True, device=torch.device("cpu"), name="update")
    outs = [graphed() for _ in range(5)]
    assert len(runs) == 2 and len(replays) == 4 and graphed.graph is not None
    assert outs[0].item() == 1.0 and all(o is outs[1] for o in outs[1:])
    plain = GraphedCall(fn, enabled=False, device=torch.device("cpu"), name="update")
    [plain() for _ in range(3)]
    assert len(runs) == 5 and plain.graph is None


def test_a_trainer_rebuilt_from_its_state_continues_exactly(planar):
    """state_dict -> from_state (a checkpoint's round trip, through torch.save) in a new simulation: the updates
    after it give bitwise the weights, Adam moments, learning rates and minibatch orders of an uninterrupted trainer."""
    import io

    cfg = tiny_cfg(kl_schedule="epoch")
    gen = torch.Generator().manual_seed(2)
    ros = [synthetic_rollout(2, cfg.envs_per_seed, cfg.horizon, 6, gen) for _ in range(3)]
    straight, first = tiny_trainer(planar, [4, 9], cfg), tiny_trainer(planar, [4, 9], cfg)
    for ro in ros:
        straight.update(ro)
    first.update(ros[0])
    first.epoch = 1
    buf = io.BytesIO()
    torch.save(first.state_dict(), buf)
    buf.seek(0)
    from hexdesign.rl.ppo import BatchedPPO

    resumed = BatchedPPO.from_state(torch.load(buf, weights_only=True), tiny_trainer(planar, [0, 0], cfg).sim, cfg)
    assert resumed.seeds == [4, 9] and resumed.epoch == 1
    for ro in ros[1:]:
        resumed.update(ro)
    for a, b in zip(straight.model.state_dict().values(), resumed.model.state_dict().values()):
        assert torch.equal(a, b)
    for k, v in straight.optim.state[straight.flat.param].items():
        assert torch.equal(v, resumed.optim.state[resumed.flat.param][k]), k
    assert torch.equal(straight.lr, resumed.lr) and torch.equal(straight._permutations(), resumed._permutations())


def test_matmul_precision_holds_while_training_and_is_restored_after(planar, monkeypatch):
    """ppo.matmul_precision is torch's process-wide setting: in force during the epoch's rollout and update (where
    CUDA graphs capture their kernels), back to what it was after the epoch, also when the epoch raises; and the
    default leaves training as it was (same weights as a trainer that never touches the setting)."""
    from hexdesign.rl import ppo as ppo_module

    seen = []
    orig_update = ppo_module.BatchedPPO.update
    monkeypatch.setattr(ppo_module.BatchedPPO, "update", lambda self, ro: seen.append(torch.get_float32_matmul_precision()) or orig_update(self, ro))
    before = torch.get_float32_matmul_precision()
    tr = tiny_trainer(planar, [1], tiny_cfg(matmul_precision="medium"))
    tr.train_epoch()
    assert seen == ["medium"] and torch.get_float32_matmul_precision() == before
    monkeypatch.setattr(ppo_module.BatchedPPO, "update", lambda self, ro: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        tr.train_epoch()
    assert torch.get_float32_matmul_precision() == before
    monkeypatch.setattr(ppo_module.BatchedPPO, "update", orig_update)
    a, b = (tiny_trainer(planar, [5], tiny_cfg(**kw)) for kw in ({}, {"matmul_precision": "highest"}))
    monkeypatch.setattr(ppo_module, "matmul_precision", lambda p: __import__("contextlib").nullcontext())
    a.train_epoch()
    monkeypatch.undo()
    b.train_epoch()
    for pa, pb in zip(a.model.parameters(), b.model.parameters()):
        assert torch.equal(pa, pb)


class _HostSyncs(torch.utils._python_dispatch.TorchDispatchMode):
    """Records every op that reads a tensor's value back to the host (`.item()`, `bool(t)`, `if t.any():`): on a
    GPU each is a sync that no CUDA graph can hold. Found on the CPU, where they cost nothing and break nothing."""

    SYNCS = ("aten::_local_scalar_dense", "aten::is_nonzero", "aten::item")

    def __init__(self, constants=()):
        """constants: tensors that stay on the CPU on every machine (reading them is no sync)."""
        super().__init__()
        self.seen = []
        self.constants = {t.data_ptr() for t in constants}

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func._schema.name in self.SYNCS and args[0].data_ptr() not in self.constants:
            import traceback

            frames = [f for f in traceback.extract_stack()[:-1] if "_python_dispatch" not in f.filename and "torch/_" not in f.filename]
            where = [f"{f.filename.split('site-packages/')[-1]}:{f.lineno}" for f in frames[::-1][:4]]
            self.seen.append(f"{func._schema.name} at " + " <- ".join(where))
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("loss_impl", ["native", "torchrl"])
def test_the_captured_phases_never_read_a_value_back_to_the_host(planar, loss_impl):
    """What the CUDA graphs capture (the update's minibatch passes with every loss term, and the rollout's GAE and
    value normalizer) holds no host sync: one would invalidate the capture on a GPU, and the phase would then run
    eagerly (torchrl's ClipPPOLoss checked its entropy with `isfinite().all()`; see rl/torchrl_loss.py)."""
    tr = tiny_trainer(planar, [4, 5, 6], tiny_cfg(loss_impl=loss_impl, **EVERY_TERM))
    ro = synthetic_rollout(3, tr.cfg.envs_per_seed, tr.cfg.horizon, 6, torch.Generator().manual_seed(2))
    tr._minibatch_inputs(ro)
    tr._mb["perms"].copy_(tr._permutations())
    tr._rollout.fn()  # compiled and warmed up outside the watch (warp's first launch builds its module)
    loss_constants = list(tr._torchrl_loss.loss.buffers(recurse=False)) if tr._torchrl_loss else []
    syncs = _HostSyncs(loss_constants)
    with syncs:
        tr._update.fn()
        tr._rollout.fn()
    assert syncs.seen == [], syncs.seen
    # the watch sees syncs where there are some (the check is not vacuous)
    with _HostSyncs() as probe:
        bool(torch.ones(2).isfinite().all())
        float(torch.ones(1))
    assert len(probe.seen) == 2


def test_torchrls_loss_keeps_its_constants_on_the_cpu_whatever_the_networks_device():
    """The reads the host-sync test lets pass (ClipPPOLoss's coefficient buffers) are CPU reads on a GPU too: the
    loss is built with its buffers on the CPU even for networks on another device (here `meta`, as a stand-in)."""
    from hexdesign.rl.networks import ActorCritic
    from hexdesign.rl.torchrl_loss import StackedClipPPOLoss

    with torch.device("meta"):
        model = ActorCritic(2, 15, 6, [8, 8])
    loss = StackedClipPPOLoss(model, tiny_cfg(**EVERY_TERM)).loss
    assert {p.device.type for p in loss.parameters()} == {"meta"}
    own = list(loss.buffers(recurse=False))  # the networks' buffers (normalizers) are the trainer's, on its device
    assert {b.device.type for b in own} == {"cpu"} and len(own) >= 3


def test_torchrls_loss_clamps_with_numbers_not_its_cpu_buffers(planar):
    """On a GPU, ClipPPOLoss clamped the CUDA log-weights with bounds made from its CPU buffers: "Expected all tensors to
    be on the same device, but got min is on cpu" (H200, 2026-12-25). Every clamp of a loss pass gets numbers."""
    from torch.overrides import TorchFunctionMode

    class Clamps(TorchFunctionMode):
        def __init__(self):
            super().__init__()
            self.bounds = []

        def __torch_function__(self, func, types, args=(), kwargs=None):
            if getattr(func, "__name__", "") in ("clamp", "clip"):
                self.bounds.append([type(a).__name__ for a in (*args[1:], *(kwargs or {}).values())])
            return func(*args, **(kwargs or {}))

    tr = tiny_trainer(planar, [4, 5, 6], tiny_cfg(loss_impl="torchrl", **EVERY_TERM))
    mb = _minibatch_with_every_term(tr, 3, torch.Generator().manual_seed(8))
    with Clamps() as seen:
        tr._torchrl_loss(mb)
    assert seen.bounds and all(set(b) <= {"float", "int", "NoneType"} for b in seen.bounds), seen.bounds

"""PPO for S independent runs trained together in one simulation (CleanRL-style, top to bottom).

Environments are partitioned run-major: run r owns envs [r E, (r+1) E). Every per-run quantity
(weights, Adam moments, normalizers, learning rate, minibatch order) is separate, so a run in
the batch learns exactly as it would alone. GAE is torchrl's functional estimator; the loss is
torchrl's ClipPPOLoss written over stacked weights (tests compare both against direct computations
and against ClipPPOLoss itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torchrl.objectives.value.functional import generalized_advantage_estimate

from hexdesign.rl.config import PPOConfig
from hexdesign.rl.networks import ActorCritic
from hexdesign.rl.timing import PhaseTimer
from hexdesign.sim.simulator import OBS_DIM, Simulator

LOG_2PI = math.log(2 * math.pi)


def gaussian_log_prob(x, mu, log_std):
    return (-0.5 * ((x - mu) / log_std.exp()).square() - log_std - 0.5 * LOG_2PI).sum(-1)


def gaussian_kl(mu0, log_std0, mu1, log_std1):
    """KL(N0 || N1) summed over action dims."""
    v0, v1 = (2 * log_std0).exp(), (2 * log_std1).exp()
    return (log_std1 - log_std0 + (v0 + (mu0 - mu1).square()) / (2 * v1) - 0.5).sum(-1)


@dataclass
class Rollout:
    """One epoch's transitions, shaped (S, E, T, ...) so time is dim -2 for the scalar fields."""

    obs: torch.Tensor  # normalized observations (S, E, T, 15)
    next_obs: torch.Tensor | None  # normalized next observations (for CAPS), or None
    actions: torch.Tensor
    log_prob: torch.Tensor  # (S, E, T)
    mu: torch.Tensor
    log_std: torch.Tensor  # (S, 1, 1, M)
    value: torch.Tensor  # normalized value predictions (S, E, T)
    advantage: torch.Tensor
    returns: torch.Tensor  # normalized value targets
    reward: torch.Tensor
    raw_obs: torch.Tensor  # for the normalizer update
    gate_event: torch.Tensor  # crossed - 10 missed at each step (S, E, T)
    terminated: torch.Tensor  # crashes (S, E, T)


def rollout_stats(ro: Rollout, episode_steps: int) -> dict:
    """What the runs did while exploring, per run (S,): mean reward per step; gates crossed and missed
    and crashes per episode length of flight; mean distance to the next gate (the hover-trap signature:
    no gate events and a distance that stays near the start's)."""
    per_episode = episode_steps / ro.reward[0].numel()
    return {
        "reward": ro.reward.mean((1, 2)),
        "crossed": (ro.gate_event > 0).sum((1, 2)) * per_episode,
        "missed": (ro.gate_event < 0).sum((1, 2)) * per_episode,
        "crashes": ro.terminated.sum((1, 2)) * per_episode,
        "gate_distance": ro.raw_obs[..., :3].norm(dim=-1).mean((1, 2)),
    }


class BatchedPPO:
    def __init__(self, sim: Simulator, seeds: list[int], cfg: PPOConfig, model: ActorCritic | None = None, first_epoch: int = 0):
        cfg.validate()
        self.sim, self.cfg = sim, cfg
        self.seeds = list(seeds)
        self.S, self.E = len(seeds), cfg.envs_per_seed
        if sim.num_envs != self.S * self.E:
            raise ValueError(f"the simulation has {sim.num_envs} envs, expected {self.S} runs x {self.E}")
        self.M = sim.num_motors
        self.device = sim.device
        if cfg.stagger_episodes:
            sim.stagger_episodes(seed=self.seeds[0] + first_epoch)
        if model is None:
            model = ActorCritic(self.S, OBS_DIM, self.M, list(cfg.hidden), cfg.init_log_std, seed=0)
            # each run's initial weights come from its own seed, whatever its position in the batch
            for r, s in enumerate(self.seeds):
                single = ActorCritic(1, OBS_DIM, self.M, list(cfg.hidden), cfg.init_log_std, seed=s)
                with torch.no_grad():
                    for p, q in zip(model.parameters(), single.parameters()):
                        p[r] = q[0]
        self.model = model.to(self.device)
        self.use_graph = cfg.cuda_graph and self.device.type == "cuda"
        self.optim = torch.optim.Adam(self.model.parameters(), lr=1.0, eps=1e-8, capturable=self.use_graph)
        self.lr = torch.full((self.S,), cfg.lr, device=self.device)
        self._graph = None  # the captured minibatch step, its static inputs and outputs
        self._eager_steps = 0
        self.epoch = first_epoch
        self.generators = [torch.Generator(device=self.device).manual_seed(1000 + s) for s in self.seeds]
        self.timer = PhaseTimer(self.device)  # seconds in rollout and update (self.timer.collect())

    # ------------------------------------------------------------------ acting
    def _obs(self) -> torch.Tensor:
        return self.sim.obs.reshape(self.S, self.E, OBS_DIM)

    def _noise(self, shape) -> torch.Tensor:
        return torch.stack([torch.randn(shape, generator=g, device=self.device) for g in self.generators])

    @torch.no_grad()
    def rollout(self) -> Rollout:
        cfg, m, T = self.cfg, self.model, self.cfg.horizon
        self.sim.set_curriculum(cfg.curriculum(self.epoch))
        S, E, M = self.S, self.E, self.M
        raw = torch.empty(S, E, T, OBS_DIM, device=self.device)
        obs_n = torch.empty_like(raw)  # what the policy saw: normalized once, reused by the update
        final = torch.empty_like(raw)
        acts = torch.empty(S, E, T, M, device=self.device)
        mus = torch.empty_like(acts)
        rew = torch.empty(S, E, T, device=self.device)
        term = torch.empty(S, E, T, dtype=torch.bool, device=self.device)
        done = torch.empty_like(term)
        gate = torch.empty_like(rew)
        std = m.log_std.exp()
        for t in range(T):
            o = self._obs()
            raw[:, :, t] = o
            obs_n[:, :, t] = m.normalized_obs(o, cfg.obs_clip)
            mu = m.actor(obs_n[:, :, t])
            a = mu + std * self._noise((E, M))
            mus[:, :, t], acts[:, :, t] = mu, a
            self.sim.step(a.reshape(S * E, M))
            rew[:, :, t] = self.sim.reward.reshape(S, E)
            gate[:, :, t] = self.sim.gate_event.reshape(S, E)
            term[:, :, t] = self.sim.terminated.reshape(S, E).bool()
            done[:, :, t] = self.sim.done.reshape(S, E)
            final[:, :, t] = self.sim.final_obs.reshape(S, E, OBS_DIM)
        last = self._obs()
        # the observation after each transition: the next one, or the terminal one where an episode ended
        nxt = torch.cat([raw[:, :, 1:], last[:, :, None]], dim=2)
        nxt = torch.where(done[..., None], final, nxt)
        nxt_n = m.normalized_obs(nxt.reshape(S, E * T, OBS_DIM), cfg.obs_clip).reshape(S, E, T, OBS_DIM)
        value_n = m.critic(obs_n.reshape(S, E * T, OBS_DIM)).reshape(S, E, T)
        next_value_n = m.critic(nxt_n.reshape(S, E * T, OBS_DIM)).reshape(S, E, T)
        denorm = (lambda v: m.value_norm.denormalize(v.reshape(S, -1, 1)).reshape(v.shape)) if cfg.normalize_value else (lambda v: v)
        value_raw = denorm(value_n)
        adv, ret = generalized_advantage_estimate(
            cfg.gamma, cfg.gae_lambda, value_raw[..., None], denorm(next_value_n)[..., None], rew[..., None],
            done[..., None], term[..., None], time_dim=-2,
        )
        adv, ret = adv[..., 0], ret[..., 0]
        if cfg.normalize_value:
            m.update_value_norm(ret.reshape(S, -1, 1), cfg.value_norm_ema, cfg.value_norm_preserve)
            norm = lambda v: m.value_norm.normalize(v.reshape(S, -1, 1)).reshape(S, E, T)
            ret = norm(ret)
            if cfg.value_norm_preserve:  # the rescaled critic predicts the old values in the new units: clip around those
                value_n = norm(value_raw)
        logp = gaussian_log_prob(acts, mus, m.log_std[:, :, None])
        return Rollout(obs_n, nxt_n if self._caps else None, acts, logp, mus, m.log_std.detach()[:, :, None].clone(), value_n, adv, ret, rew, raw, gate, term)

    @property
    def _caps(self) -> bool:
        return self.cfg.smooth_temporal_coef > 0 or self.cfg.smooth_spatial_coef > 0

    # ------------------------------------------------------------------ learning
    def loss(self, mb: dict) -> tuple[torch.Tensor, dict]:
        """Per-run PPO loss on a minibatch of shape (S, B, ...); returns (loss (S,), stats)."""
        cfg, m = self.cfg, self.model
        mu = m.actor(mb["obs"])
        log_std = m.log_std
        logp = gaussian_log_prob(mb["actions"], mu, log_std)
        ratio = (logp - mb["log_prob"]).exp()
        adv = mb["advantage"]
        policy = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean(1)
        v = m.critic(mb["obs"])[..., 0]
        v_clipped = mb["value"] + (v - mb["value"]).clamp(-cfg.value_clip, cfg.value_clip)
        value = torch.max((v - mb["returns"]).square(), (v_clipped - mb["returns"]).square()).mean(1)
        bounds = ((mu - 1.1).clamp(min=0).square() + (-1.1 - mu).clamp(min=0).square()).sum(-1).mean(1)
        entropy = (log_std + 0.5 * (1 + LOG_2PI)).sum(-1).expand(-1, mu.shape[1]).mean(1)
        loss = policy + 0.5 * cfg.value_coef * value + cfg.bounds_coef * bounds - cfg.entropy_coef * entropy
        if self._caps:
            if cfg.smooth_temporal_coef > 0:
                loss = loss + cfg.smooth_temporal_coef * (mu - m.actor(mb["next_obs"])).norm(dim=-1).mean(1)
            if cfg.smooth_spatial_coef > 0:
                near = mb["obs"] + cfg.smooth_spatial_sigma * torch.randn_like(mb["obs"])
                loss = loss + cfg.smooth_spatial_coef * (mu - m.actor(near)).norm(dim=-1).mean(1)
        with torch.no_grad():
            kl = gaussian_kl(mb["mu"], mb["log_std"], mu, log_std).mean(1)
        return loss, {"policy_loss": policy.detach(), "value_loss": value.detach(), "kl": kl}

    def _clip_and_step(self) -> None:
        params = [p for p in self.model.parameters() if p.grad is not None]
        sq = sum(p.grad.reshape(self.S, -1).square().sum(1) for p in params)
        scale = (self.cfg.max_grad_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
        before = [p.detach().clone() for p in params]
        for p in params:
            p.grad.mul_(scale.view(-1, *[1] * (p.dim() - 1)))
        self.optim.step()  # Adam with lr = 1: the learning rate is applied per run below
        with torch.no_grad():
            for p, b in zip(params, before):
                p.copy_(b + self.lr.view(-1, *[1] * (p.dim() - 1)) * (p - b))

    def _adapt_lr(self, kl: torch.Tensor) -> None:
        c = self.cfg
        lr = torch.where(kl > 2 * c.kl_target, (self.lr / 1.5).clamp(min=c.lr_min), self.lr)
        self.lr.copy_(torch.where(kl < 0.5 * c.kl_target, (lr * 1.5).clamp(max=c.lr_max), lr))  # in place: graph-safe

    def _step(self, mb: dict) -> dict:
        """One minibatch step: loss, backward, per-run clipping, Adam, learning-rate adaptation."""
        loss, st = self.loss(mb)
        loss.sum().backward()
        self._clip_and_step()
        if self.cfg.kl_schedule == "minibatch":
            self._adapt_lr(st["kl"])
        return st

    def _minibatch_step(self, mb: dict) -> dict:
        """Eager for the first steps (warm-up, on a side stream when graphs are used), then a CUDA graph."""
        if not self.use_graph:
            self.optim.zero_grad(set_to_none=True)
            return self._step(mb)
        if self._graph is not None:
            g, static_mb, static_st = self._graph
            for k, v in mb.items():
                static_mb[k].copy_(v)
            g.replay()
            return {k: v.clone() for k, v in static_st.items()}
        side = torch.cuda.Stream(self.device)
        side.wait_stream(torch.cuda.current_stream(self.device))
        with torch.cuda.stream(side):
            self.optim.zero_grad(set_to_none=True)
            st = self._step(mb)
        torch.cuda.current_stream(self.device).wait_stream(side)
        self._eager_steps += 1
        if self._eager_steps == 3:  # capture after three warm-up steps; the next step replays it
            static_mb = {k: v.clone() for k, v in mb.items()}
            self.optim.zero_grad(set_to_none=True)
            g = torch.cuda.CUDAGraph()
            with torch.cuda.graph(g):
                static_st = self._step(static_mb)
            self._graph = (g, static_mb, static_st)
        return st

    def update(self, ro: Rollout, perms: torch.Tensor | None = None) -> dict:
        """update_epochs passes of minibatch SGD. perms (update_epochs, S, E*T) fixes the sample order."""
        cfg, S = self.cfg, self.S
        n = self.E * cfg.horizon
        flat = {
            "obs": ro.obs.reshape(S, n, OBS_DIM), "actions": ro.actions.reshape(S, n, self.M),
            "log_prob": ro.log_prob.reshape(S, n), "mu": ro.mu.reshape(S, n, self.M), "value": ro.value.reshape(S, n),
            "returns": ro.returns.reshape(S, n),
        }
        adv = ro.advantage.reshape(S, n)
        flat["advantage"] = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8)
        if ro.next_obs is not None:
            flat["next_obs"] = ro.next_obs.reshape(S, n, OBS_DIM)
        log_std_old = ro.log_std.reshape(S, 1, self.M)
        rows = torch.arange(S, device=self.device)[:, None]
        stats = []
        for k in range(cfg.update_epochs):
            first = len(stats)
            perm = perms[k] if perms is not None else torch.stack([torch.randperm(n, generator=g, device=self.device) for g in self.generators])
            for start in range(0, n, cfg.minibatch_size):
                idx = perm[:, start:start + cfg.minibatch_size]
                mb = {key: v[rows, idx] for key, v in flat.items()}
                mb["log_std"] = log_std_old.expand(S, 1, self.M)
                stats.append(self._minibatch_step(mb))
            if cfg.kl_schedule == "epoch":
                self._adapt_lr(torch.stack([st["kl"] for st in stats[first:]]).mean(0))
        self.model.obs_norm.update(ro.raw_obs.reshape(S, -1, OBS_DIM))
        return {k: torch.stack([s[k] for s in stats]).mean(0) for k in stats[0]}

    def train_epoch(self) -> dict:
        t0 = self.timer.mark()
        ro = self.rollout()
        t1 = self.timer.mark()
        stats = self.update(ro)
        self.timer.add("rollout", t0, t1)
        self.timer.add("update", t1, self.timer.mark())
        stats.update(rollout_stats(ro, self.sim.episode_steps))
        self.epoch += 1
        return stats

    def select(self, runs: list[int], sim: Simulator) -> "BatchedPPO":
        """Continue with a subset of the runs (sequential halving) in a smaller simulation."""
        idx = torch.as_tensor(runs, device=self.device)
        new = BatchedPPO(sim, [self.seeds[r] for r in runs], self.cfg, self.model.select(idx), first_epoch=self.epoch)
        params_old = list(self.model.parameters())
        for p_new, p_old in zip(new.model.parameters(), params_old):
            st = self.optim.state.get(p_old)
            if st:
                new.optim.state[p_new] = {k: (v[idx].clone() if v.dim() > 0 and v.shape[0] == self.S else v.clone()) for k, v in st.items()}
        new.lr = self.lr[idx].clone()
        new.generators = [self.generators[r] for r in runs]
        return new

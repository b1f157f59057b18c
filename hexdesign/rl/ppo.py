"""PPO for S independent runs trained together in one simulation (CleanRL-style, top to bottom).

One epoch, in the order this file reads: `rollout` (T control steps of the policy in the simulation,
then GAE over the denormalized values, the value normalizer's update and the normalized targets),
`update` (each run's minibatch orders, `update_epochs` passes of minibatch steps: loss, gradients,
per-run clipping, Adam, KL-adaptive learning rate; then the observation normalizer's update).
On CUDA each phase is one `GraphedCall` (hexdesign.rl.graphed): captured once, replayed after.

Environments are partitioned run-major: run r owns envs [r E, (r+1) E). Every per-run quantity
(weights, Adam moments, normalizers, learning rate, minibatch order) is separate, so a run in
the batch learns exactly as it would alone. GAE is torchrl's functional estimator; the loss is
torchrl's ClipPPOLoss over the stacked runs (`ppo.loss_impl=torchrl`) or the same terms written out
(`native`, the default while it is faster: BENCHMARKS.md); tests compare both against NumPy and each other.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import torch
from torchrl.objectives.value.functional import generalized_advantage_estimate

from hexdesign.rl.config import PPOConfig
from hexdesign.rl.flat_params import FlatParameters
from hexdesign.rl.graphed import GraphedCall
from hexdesign.rl.networks import ActorCritic
from hexdesign.rl.timing import PhaseTimer
from hexdesign.rl.torchrl_loss import StackedClipPPOLoss
from hexdesign.sim.simulator import OBS_DIM, Simulator

LOG_2PI = math.log(2 * math.pi)
STATS = ("policy_loss", "value_loss", "kl")  # what each minibatch step reports, per run


@contextmanager
def matmul_precision(precision: str):
    """torch's float32 matrix-product precision set to `precision` inside the block and restored after: a
    process-wide setting, so one trainer's `ppo.matmul_precision` must not leak into the next evaluation's.
    Under CUDA graphs the captured kernels keep the precision of their capture."""
    before = torch.get_float32_matmul_precision()
    torch.set_float32_matmul_precision(precision)
    try:
        yield
    finally:
        torch.set_float32_matmul_precision(before)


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
        self.flat = FlatParameters(list(self.model.parameters()), self.S)  # after .to(): it re-points the parameters
        cuda = self.device.type == "cuda"
        self.optim = torch.optim.Adam([self.flat.param], lr=1.0, eps=1e-8, capturable=cfg.cuda_graph and cuda, fused=cfg.fused_adam or None)
        self._before_step = torch.empty_like(self.flat.data)
        self.lr = torch.full((self.S,), cfg.lr, device=self.device)
        self._rows = torch.arange(self.S, device=self.device)[:, None]
        self.epoch = first_epoch
        self.generators = [torch.Generator(device=self.device).manual_seed(1000 + s) for s in self.seeds]
        self.timer = PhaseTimer(self.device)  # seconds in rollout and update (self.timer.collect())
        # the rollout's buffers: static inputs and outputs of its graph, reused by every rollout
        S, E, T, M = self.S, self.E, cfg.horizon, self.M
        f = lambda *shape, dtype=torch.float32: torch.empty(S, E, T, *shape, dtype=dtype, device=self.device)
        self._ro = dict(raw=f(OBS_DIM), obs_n=f(OBS_DIM), final=f(OBS_DIM), acts=f(M), mus=f(M), rew=f(), gate=f(),
                        term=f(dtype=torch.bool), done=f(dtype=torch.bool), noise=torch.empty(S, T, E, M, device=self.device))
        self._mb = None  # the update's static inputs (samples, log-std, orders), allocated by the first update
        self._torchrl_loss = StackedClipPPOLoss(self.model, cfg) if cfg.loss_impl == "torchrl" else None
        self._minibatch_loss = torch.compile(self.loss, dynamic=False, mode=cfg.compile_mode) if cfg.compile_loss else self.loss
        self._rollout = GraphedCall(self._collect, cfg.rollout_cuda_graph and cuda, self.device, "rollout")
        self._update = GraphedCall(self._passes, cfg.cuda_graph and cuda, self.device, "update", warmup_on_side_stream=True)

    def train_epoch(self) -> dict:
        t0 = self.timer.mark()
        with matmul_precision(self.cfg.matmul_precision):
            ro = self.rollout()
            t1 = self.timer.mark()
            stats = self.update(ro)
        self.timer.add("rollout", t0, t1)
        self.timer.add("update", t1, self.timer.mark())
        stats.update(rollout_stats(ro, self.sim.episode_steps))
        self.epoch += 1
        return stats

    # ------------------------------------------------------------------ rollout
    @torch.no_grad()
    def rollout(self) -> Rollout:
        """One epoch's transitions. Its tensors are the trainer's buffers: valid until the next rollout."""
        self.sim.set_curriculum(self.cfg.curriculum(self.epoch))
        for r, g in enumerate(self.generators):  # one draw per run and epoch (on the CPU the same numbers as T draws)
            self._ro["noise"][r].normal_(generator=g)
        return self._rollout()

    def _obs(self) -> torch.Tensor:
        return self.sim.obs.reshape(self.S, self.E, OBS_DIM)

    def _collect(self) -> Rollout:
        """The T control steps (act on the normalized observation, step the simulation, record), then what the
        update needs from them: GAE over the denormalized values, the value normalizer's update, normalized
        targets, the behaviour policy's log-probabilities."""
        cfg, m, S, E, T, b = self.cfg, self.model, self.S, self.E, self.cfg.horizon, self._ro
        std = m.log_std.exp()
        for t in range(T):
            o = self._obs()
            b["raw"][:, :, t] = o
            obs_n = m.normalized_obs(o, cfg.obs_clip)
            b["obs_n"][:, :, t] = obs_n  # what the policy saw: normalized once, reused by the update
            mu = m.actor(obs_n)
            a = mu + std * b["noise"][:, t]
            b["mus"][:, :, t], b["acts"][:, :, t] = mu, a
            self.sim.step(a.reshape(S * E, self.M))
            b["rew"][:, :, t] = self.sim.reward.reshape(S, E)
            b["gate"][:, :, t] = self.sim.gate_event.reshape(S, E)
            b["term"][:, :, t] = self.sim.terminated.reshape(S, E).bool()
            b["done"][:, :, t] = self.sim.done.reshape(S, E)
            b["final"][:, :, t] = self.sim.final_obs.reshape(S, E, OBS_DIM)
        raw, obs_n, final, acts, mus, rew, gate, term, done = (b[k] for k in ("raw", "obs_n", "final", "acts", "mus", "rew", "gate", "term", "done"))
        # GAE: the observation after each transition is the next one, or the terminal one where an episode ended
        nxt = torch.cat([raw[:, :, 1:], self._obs()[:, :, None]], dim=2)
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
        # the value normalizer learns this epoch's returns; the critic's targets are in its new units
        if cfg.normalize_value:
            m.update_value_norm(ret.reshape(S, -1, 1), cfg.value_norm_ema, cfg.value_norm_preserve)
            norm = lambda v: m.value_norm.normalize(v.reshape(S, -1, 1)).reshape(S, E, T)
            ret = norm(ret)
            if cfg.value_norm_preserve:  # the rescaled critic predicts the old values in the new units: clip around those
                value_n = norm(value_raw)
        logp = gaussian_log_prob(acts, mus, m.log_std[:, :, None])
        return Rollout(obs_n, nxt_n if self._caps else None, acts, logp, mus, m.log_std.detach()[:, :, None].clone(), value_n, adv, ret,
                       rew, raw, gate, term)

    @property
    def _caps(self) -> bool:
        return self.cfg.smooth_temporal_coef > 0 or self.cfg.smooth_spatial_coef > 0

    # ------------------------------------------------------------------ update
    def update(self, ro: Rollout, perms: torch.Tensor | None = None) -> dict:
        """update_epochs passes of minibatch SGD, then the observation normalizer learns the rollout's
        observations. perms (update_epochs, S, E*T) fixes the sample order."""
        self._minibatch_inputs(ro)
        self._mb["perms"].copy_(perms if perms is not None else self._permutations())
        stats = self._update()
        self.model.obs_norm.update(ro.raw_obs.reshape(self.S, -1, OBS_DIM))
        return dict(zip(STATS, stats.mean(0)))

    def _minibatch_inputs(self, ro: Rollout) -> None:
        """Copy what the minibatches sample into one (S, n, D) tensor (one gather per minibatch instead of
        one per field), with the advantages normalized per run; the buffers persist (a graph's static inputs)."""
        S, n, M = self.S, self.E * self.cfg.horizon, self.M
        adv = ro.advantage.reshape(S, n)
        fields = {
            "obs": ro.obs.reshape(S, n, OBS_DIM), "actions": ro.actions.reshape(S, n, M), "mu": ro.mu.reshape(S, n, M),
            "log_prob": ro.log_prob.reshape(S, n, 1), "value": ro.value.reshape(S, n, 1), "returns": ro.returns.reshape(S, n, 1),
            "advantage": ((adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8))[..., None],
        }
        if ro.next_obs is not None:
            fields["next_obs"] = ro.next_obs.reshape(S, n, OBS_DIM)
        if self.cfg.smooth_spatial_coef > 0:  # CAPS's observation perturbation: each run's from its own generator (see loss)
            fields["obs_noise"] = torch.empty(S, n, OBS_DIM, device=self.device)
            for r, g in enumerate(self.generators):
                fields["obs_noise"][r].normal_(generator=g)
        if self._mb is None:
            columns, start = {}, 0
            for k, v in fields.items():  # width-1 fields become (S, B) views of the gathered minibatch
                columns[k] = start if v.shape[-1] == 1 else slice(start, start + v.shape[-1])
                start += v.shape[-1]
            self._mb = {"columns": columns, "samples": torch.empty(S, n, start, device=self.device),
                        "log_std": torch.empty(S, 1, M, device=self.device),
                        "perms": torch.empty(self.cfg.update_epochs, S, n, dtype=torch.long, device=self.device)}
        torch.cat(list(fields.values()), -1, out=self._mb["samples"])
        self._mb["log_std"].copy_(ro.log_std.reshape(S, 1, M))

    def _permutations(self) -> torch.Tensor:
        """Each run's minibatch order for all update_epochs passes, (K, S, n): the argsort of uniform keys
        drawn from the run's own generator (float64: ties are rarer than one in a million permutations).
        One draw per run and one batched sort instead of K randperm calls per run."""
        K, n = self.cfg.update_epochs, self.E * self.cfg.horizon
        keys = torch.empty(self.S, K, n, dtype=torch.float64, device=self.device)
        for r, g in enumerate(self.generators):
            keys[r].uniform_(generator=g)
        return keys.argsort(-1).transpose(0, 1)

    def _passes(self) -> torch.Tensor:
        """The update_epochs passes of minibatch steps over the inputs; the STATS of every step (steps, 3, S).
        One minibatch step: gather, loss, gradients, per-run clipping, Adam, learning-rate adaptation."""
        cfg, n, mb = self.cfg, self.E * self.cfg.horizon, self._mb
        stats = []
        for perm in mb["perms"]:
            first = len(stats)
            for start in range(0, n, cfg.minibatch_size):
                samples = mb["samples"][self._rows, perm[:, start:start + cfg.minibatch_size]]
                batch = {k: samples[..., c] for k, c in mb["columns"].items()}
                batch["log_std"] = mb["log_std"]
                loss, st = self._minibatch_loss(batch)
                self.flat.set_grads(torch.autograd.grad(loss.sum(), self.flat.params))  # one copy, no accumulation per parameter
                self._clip_and_step()
                if cfg.kl_schedule == "minibatch":
                    self._adapt_lr(st["kl"])
                stats.append(torch.stack([st[k] for k in STATS]))
            if cfg.kl_schedule == "epoch":
                self._adapt_lr(torch.stack(stats[first:]).mean(0)[STATS.index("kl")])
        return torch.stack(stats)

    def loss(self, mb: dict) -> tuple[torch.Tensor, dict]:
        """Per-run PPO loss on a minibatch of shape (S, B, ...); returns (loss (S,), stats). The clipped
        surrogate, clipped value loss and entropy bonus come from torchrl's ClipPPOLoss
        (`ppo.loss_impl=torchrl`) or the same terms written here (`native`); the bounds and CAPS terms
        are added to either."""
        cfg, m = self.cfg, self.model
        log_std = m.log_std
        if self._torchrl_loss is not None:
            policy, value, entropy, mu = self._torchrl_loss(mb)
            loss = policy + 0.5 * cfg.value_coef * value
            if entropy is not None:
                loss = loss + entropy
        else:
            mu = m.actor(mb["obs"])
            logp = gaussian_log_prob(mb["actions"], mu, log_std)
            ratio = (logp - mb["log_prob"]).exp()
            adv = mb["advantage"]
            policy = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean(1)
            v = m.critic(mb["obs"])[..., 0]
            v_clipped = mb["value"] + (v - mb["value"]).clamp(-cfg.value_clip, cfg.value_clip)
            value = torch.max((v - mb["returns"]).square(), (v_clipped - mb["returns"]).square()).mean(1)
            loss = policy + 0.5 * cfg.value_coef * value
            if cfg.entropy_coef:  # the Gaussian's entropy depends on log_std only
                loss = loss - cfg.entropy_coef * (log_std + 0.5 * (1 + LOG_2PI)).sum((-2, -1))
        # terms with a zero weight are skipped, not multiplied by 0: on a GPU each op is a kernel launch
        if cfg.bounds_coef:
            loss = loss + cfg.bounds_coef * (mu.abs() - 1.1).clamp(min=0).square().sum(-1).mean(1)  # rl_games' bound loss
        if self._caps:
            if cfg.smooth_temporal_coef > 0:
                loss = loss + cfg.smooth_temporal_coef * (mu - m.actor(mb["next_obs"])).norm(dim=-1).mean(1)
            if cfg.smooth_spatial_coef > 0:
                # the perturbation update() drew for each sample from its run's generator (one per sample and update, the
                # same in every pass): reproducible, restored with the generators on resume, the same in a batch as alone;
                # only a minibatch built without it (a direct call) draws from torch's global generator
                noise = mb["obs_noise"] if "obs_noise" in mb else torch.randn_like(mb["obs"])
                near = mb["obs"] + cfg.smooth_spatial_sigma * noise
                loss = loss + cfg.smooth_spatial_coef * (mu - m.actor(near)).norm(dim=-1).mean(1)
        with torch.no_grad():
            kl = gaussian_kl(mb["mu"], mb["log_std"], mu, log_std).mean(1)
        return loss, {"policy_loss": policy.detach(), "value_loss": value.detach(), "kl": kl}

    @torch.no_grad()
    def _clip_and_step(self) -> None:
        """Per-run gradient-norm clipping, Adam, per-run learning rate: on the flat (S, P) buffers."""
        g, w = self.flat.grad, self.flat.data
        g.mul_((self.cfg.max_grad_norm / (torch.linalg.vector_norm(g, dim=1) + 1e-6)).clamp(max=1.0)[:, None])
        self._before_step.copy_(w)
        self.optim.step()  # Adam with lr = 1: each run's learning rate scales its step below
        torch.lerp(self._before_step, w, self.lr[:, None], out=w)  # elementwise, so writing over an input is safe

    def _adapt_lr(self, kl: torch.Tensor) -> None:
        c = self.cfg
        lr = torch.where(kl > 2 * c.kl_target, (self.lr / 1.5).clamp(min=c.lr_min), self.lr)
        self.lr.copy_(torch.where(kl < 0.5 * c.kl_target, (lr * 1.5).clamp(max=c.lr_max), lr))  # in place: graph-safe

    # ------------------------------------------------------------------ runs: health, subsets, checkpoints
    def nonfinite_runs(self) -> torch.Tensor:
        """(S,) True where a run's weights or normalizer statistics hold a NaN or an infinity. One reduction per
        tensor and no host sync: the caller reads it once per halving stage, not per step."""
        bad = torch.zeros(self.S, dtype=torch.bool, device=self.device)
        for v in self.model.state_dict().values():
            bad |= ~torch.isfinite(v.reshape(self.S, -1)).all(1)
        return bad

    def select(self, runs: list[int], sim: Simulator) -> BatchedPPO:
        """Continue with a subset of the runs (sequential halving) in a smaller simulation."""
        idx = torch.as_tensor(runs, device=self.device)
        new = BatchedPPO(sim, [self.seeds[r] for r in runs], self.cfg, self.model.select(idx), first_epoch=self.epoch)
        st = self.optim.state.get(self.flat.param)
        if st:
            new.optim.state[new.flat.param] = {k: (v[idx].clone() if v.dim() > 0 and v.shape[0] == self.S else v.clone()) for k, v in st.items()}
        new.lr = self.lr[idx].clone()
        new.generators = [self.generators[r] for r in runs]
        return new

    def state_dict(self) -> dict:
        """What training continues from, as plain tensors and numbers (torch.load(weights_only=True)): the runs'
        seeds and epoch, weights and normalizers, Adam's moments, learning rates and random generators."""
        st = self.optim.state.get(self.flat.param, {})
        return {"seeds": list(self.seeds), "epoch": self.epoch, "model": {k: v.detach().clone() for k, v in self.model.state_dict().items()},
                "adam": {k: v.clone() for k, v in st.items()}, "lr": self.lr.clone(), "generators": [g.get_state() for g in self.generators]}

    @staticmethod
    def model_from_state(state: dict, n_motors: int, cfg: PPOConfig) -> ActorCritic:
        """The runs' model (weights and normalizers) of a state_dict."""
        model = ActorCritic(len(state["seeds"]), OBS_DIM, n_motors, list(cfg.hidden), cfg.init_log_std)
        model.load_state_dict(state["model"])
        return model

    @staticmethod
    def from_state(state: dict, sim: Simulator, cfg: PPOConfig) -> BatchedPPO:
        """A trainer that continues exactly where the one that wrote `state` (state_dict) was, in `sim`."""
        model = BatchedPPO.model_from_state(state, sim.num_motors, cfg)
        new = BatchedPPO(sim, state["seeds"], cfg, model, first_epoch=state["epoch"])
        if state["adam"]:  # torch's own loader puts each moment (and, where Adam needs it, the step count) on the device
            new.optim.load_state_dict({"state": {0: state["adam"]}, "param_groups": new.optim.state_dict()["param_groups"]})
        new.lr = state["lr"].to(new.device).clone()
        for g, s in zip(new.generators, state["generators"]):
            g.set_state(s)
        return new

"""What defines a study's objective, stored with the study on its first run.

A study resumed under other settings (another evaluation protocol, task, PPO or airframe constants)
would rank task performances that are not comparable; the driver refuses that and names the fields.
"""

from __future__ import annotations

import json

import optuna
from omegaconf import DictConfig, OmegaConf

from hexdesign.errors import ConfigError

ATTR = "objective_settings"
GROUPS = ("design", "airframe", "task", "motor", "ppo", "evaluation", "objective", "repair_seed", "sim.dt_s", "sim.max_body_rate_rad_s")
# how a run executes or is labelled, not what it measures
IGNORED = ("design.xi", "objective.delay_s", "evaluation.name", "evaluation.log_every", "ppo.cuda_graph", "ppo.rollout_cuda_graph", "ppo.fused_adam")


def _added_later() -> dict[str, str]:
    """Fields added after studies were stored, with their defaults: a study stored without them ran with these."""
    from dataclasses import asdict

    from hexdesign.sim.config import RewardConfig

    return {f"task.reward.{k}": json.dumps(v, sort_keys=True) for k, v in asdict(RewardConfig()).items()}


def _flatten(value, prefix: str, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, f"{prefix}.{k}", out)
    elif prefix not in IGNORED:
        out[prefix] = json.dumps(value, sort_keys=True)


def objective_settings(dcfg: DictConfig) -> dict[str, str]:
    """Dotted config field -> JSON value, for every field that changes what an evaluation measures."""
    out: dict[str, str] = {}
    for key in GROUPS:
        node = OmegaConf.select(dcfg, key)
        if node is not None:
            _flatten(OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node, key, out)
    return out


def check_same_objective(study: optuna.Study, settings: dict[str, str], storage: str) -> None:
    """Store the settings on a new study; on a resumed one, raise if any of them changed."""
    stored = study.user_attrs.get(ATTR)
    if stored is None:
        study.set_user_attr(ATTR, settings)
        return
    stored = {**_added_later(), **stored}
    changed = [k for k in sorted(set(stored) | set(settings)) if stored.get(k) != settings.get(k)]
    if changed:
        shown = "; ".join(f"{k} = {stored.get(k, '(unset)')} there, {settings.get(k, '(unset)')} now" for k in changed[:6])
        more = f" (and {len(changed) - 6} more)" if len(changed) > 6 else ""
        raise ConfigError(changed[0], f"study '{study.study_name}' in {storage} was run with other objective settings: {shown}{more}. "
                                      "Its task performances would not be comparable: use another optimizer.study_name or "
                                      "optimizer.storage, or the study's own settings.")

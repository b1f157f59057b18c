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
GROUPS = ("design", "airframe", "task", "motor", "ppo", "evaluation", "objective", "repair_seed", "sim.dt_s", "sim.max_body_rate_rad_s",
          "sim.action_latency_steps", "sim.damping", "sim.drag", "sim.disturbance", "sim.obs_noise", "sim.randomization")
# how a run executes or is labelled, not what it measures
# (the PPO speed options compute the same loss and steps: tests/test_rl_ppo.py; TF32 products only change last bits,
# as sim.fast_math does, which is not part of the objective either)
IGNORED = ("design.xi", "objective.delay_s", "evaluation.name", "evaluation.log_every", "ppo.cuda_graph", "ppo.rollout_cuda_graph", "ppo.fused_adam",
           "ppo.loss_impl", "ppo.compile_loss", "ppo.compile_mode", "ppo.matmul_precision")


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


def _schema_default(node) -> DictConfig | None:
    """The dataclass defaults of a config node's own schema (None for an untyped node or one without defaults)."""
    cls = OmegaConf.get_type(node)
    if cls is None or cls is dict:
        return None
    try:
        return OmegaConf.structured(cls)
    except Exception:  # noqa: BLE001 - a schema with required fields has no default to compare with
        return None


def objective_defaults(dcfg: DictConfig) -> dict[str, str]:
    """Every objective field's schema default, flattened as objective_settings stores it. The rule for a field added
    to a schema later: its default reproduces the behaviour from before it existed, so a study stored without the
    field resumes when the field is at its default (and is refused otherwise). No list of added fields to keep."""
    out: dict[str, str] = {}
    for key in GROUPS:
        node = OmegaConf.select(dcfg, key)
        parent_key, _, leaf = key.rpartition(".")
        if isinstance(node, DictConfig):
            default = _schema_default(node)
        else:
            parent = _schema_default(OmegaConf.select(dcfg, parent_key) if parent_key else dcfg)
            default = parent[leaf] if parent is not None and leaf in parent else None
        if default is not None:
            _flatten(OmegaConf.to_container(default, resolve=True) if isinstance(default, DictConfig) else default, key, out)
    return out


def check_same_objective(study: optuna.Study, settings: dict[str, str], storage: str, defaults: dict[str, str] | None = None) -> None:
    """Store the settings on a new study; on a resumed one, raise if any of them changed. defaults
    (objective_defaults): a field the stored settings lack is accepted at its default (it was added since)."""
    stored = study.user_attrs.get(ATTR)
    if stored is None:
        study.set_user_attr(ATTR, settings)
        return
    legacy = defaults or {}
    known_before = [k for k in settings if k not in stored and legacy.get(k) == settings[k]]
    changed = [k for k in sorted(set(stored) | set(settings)) if stored.get(k) != settings.get(k) and k not in known_before]
    if changed:
        shown = "; ".join(f"{k} = {stored.get(k, '(unset)')} there, {settings.get(k, '(unset)')} now" for k in changed[:6])
        more = f" (and {len(changed) - 6} more)" if len(changed) > 6 else ""
        raise ConfigError(changed[0], f"study '{study.study_name}' in {storage} was run with other objective settings: {shown}{more}. "
                                      "Its task performances would not be comparable: use another optimizer.study_name or "
                                      "optimizer.storage, or the study's own settings.")
    if known_before:  # record the fields' values, so the study's settings are complete from now on
        study.set_user_attr(ATTR, {**stored, **{k: settings[k] for k in known_before}})

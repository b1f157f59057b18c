"""What defines a study's objective, stored with the study on its first run.

A study resumed under other settings (another evaluation protocol, task, PPO or airframe constants)
would rank task performances that are not comparable; the driver refuses that and names the fields.
The package set each run used is stored too (`software:<id>`): a resume under other versions is named
in a warning, or refused with `optimizer.on_software_change=refuse`.
"""

from __future__ import annotations

import json
import logging
import time

import optuna
from omegaconf import DictConfig, OmegaConf

from hexdesign import provenance
from hexdesign.errors import ConfigError

log = logging.getLogger(__name__)

ATTR = "objective_settings"
SOFTWARE = "software:"  # study user attributes, one per package set that ran the study: its versions, when first used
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


def study_software(study: optuna.Study) -> dict[str, dict]:
    """The package sets that have run a study: software id -> its record (versions, git commit, `first_used`)."""
    return {k.removeprefix(SOFTWARE): v for k, v in study.user_attrs.items() if k.startswith(SOFTWARE)}


def check_same_software(study: optuna.Study, on_change: str, storage: str, sw: dict[str, str] | None = None) -> str:
    """Record this run's package set on the study and return its id. A resumed study whose runs all used other sets
    is told apart: a warning that names every package changed since the latest set, or (on_change='refuse') a
    ConfigError before anything is recorded or run."""
    sw = provenance.software() if sw is None else sw
    sid = provenance.software_id(sw)
    known = study_software(study)
    if known and sid not in known:
        latest = max(known.values(), key=lambda r: r.get("first_used", ""))
        changed = "; ".join(provenance.differences({k: v for k, v in latest.items() if k != "first_used"}, sw))
        if on_change == "refuse":
            raise ConfigError("optimizer.on_software_change", f"study '{study.study_name}' in {storage} ran with other package "
                                                              f"versions ({changed}); its evaluations from now on could score differently. "
                                                              "Install those versions, use another optimizer.study_name, or pass "
                                                              "optimizer.on_software_change=warn to go on.")
        log.warning("study '%s' ran with other package versions until now (%s): evaluations from here on may score differently "
                    "in the last bits; each trial names its package set (history.csv's software column)", study.study_name, changed)
    if sid not in known:
        study.set_user_attr(SOFTWARE + sid, {**sw, "first_used": time.strftime("%Y-%m-%dT%H:%M:%S")})
    return sid

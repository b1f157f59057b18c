"""hexdesign-play policy=<policy.pt | MLflow run id>: a kept policy flown on a task (hexdesign.viz.play)."""

from __future__ import annotations

import logging
import sys

from omegaconf import DictConfig, OmegaConf, open_dict

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.errors import ConfigError
from hexdesign.files import print_written
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)

CHOSEN = ("design", "task")  # the groups play takes from the policy's file (trained_on) unless the command line names them


def given_keys() -> set[str]:
    """The settings the command line gave this run (this job's, in a sweep): `design`, `design.xi`, `task`, ..."""
    from hydra.core.hydra_config import HydraConfig

    return {str(o).split("=", 1)[0].lstrip("+~") for o in HydraConfig.get().overrides.task if "=" in str(o)}


def as_trained(cfg, trained: dict | None) -> tuple[dict, dict]:
    """The design and task options to fly: the command line's where it names the group (`design=...`), else the ones
    the policy was trained on (its trained_on), else the config's defaults (planar, task_b). Returns (group -> option
    name to compose anew, group -> how the flown option was chosen, in words: 'as given', 'as the policy was trained',
    'the default', with why where the policy names one that cannot be flown)."""
    from hexdesign.design.encoding import DesignEncoding
    from hexdesign.options import load_option, option_names

    given = given_keys()
    adopt, how = {}, {}
    for group in CHOSEN:
        flown = getattr(cfg, group).name
        name = (trained or {}).get(group)
        if group in given:
            how[group] = "as given"
        elif not name:
            how[group] = "the default"
        elif name not in option_names(group):  # a comparison's design name, a task of a config folder not given now
            how[group] = f"the default: the policy's {group} {name!r} is not among the {group} options"
        elif group == "design" and isinstance(load_option("design", name), DesignEncoding) and "design.xi" not in given:
            raise ConfigError("design", f"the policy was trained for a point of encoding '{name}', which its file does not record: "
                                        f"give design={name} design.xi=[...] (the xi of its evaluation's summary.json)")
        else:
            how[group] = "as the policy was trained"
            if name != flown:
                adopt[group] = name
    return adopt, how


def recomposed(adopt: dict):
    """The run's config composed again as Hydra composed it, with the options the policy names (`design=franchi`), checked
    as every run's is; the run folder's .hydra/config.yaml then records what is flown."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from hexdesign.apps.common import composed_or_refused
    from hexdesign.checked_config import checked_config
    from hexdesign.files import write_text

    hc = HydraConfig.get()
    task = [*hc.overrides.task, *(f"{g}={n}" for g, n in adopt.items())]
    loader = GlobalHydra.instance().config_loader()
    composed = composed_or_refused(lambda: loader.load_configuration(config_name=hc.job.config_name, overrides=[*hc.overrides.hydra, *task],
                                                                     run_mode=RunMode.RUN), hc.job.config_name)
    cfg = checked_config(composed, overrides=task, config_name=hc.job.config_name)
    if hc.output_subdir is not None:
        node = composed.copy()
        with open_dict(node):
            del node["hydra"]
        write_text(run_dir() / str(hc.output_subdir) / "config.yaml", OmegaConf.to_yaml(node))
    return cfg


@hexdesign_app("play")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.sim2real.export import load_policy_state
    from hexdesign.viz.play import play
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    state = load_policy_state(cfg.policy, cfg.tracking_uri, field="policy")
    trained = state.get("trained_on")
    adopt, how = as_trained(cfg, trained)
    if adopt:
        cfg = recomposed(adopt)
    log.info("flying design %s (%s) on task %s (%s)", cfg.design.name, how["design"], cfg.task.name, how["task"])
    defaults = [f"{g} {getattr(cfg, g).name}" for g in CHOSEN if g not in given_keys()]
    if not trained and defaults:  # a policy.pt of another program, or one saved before policies recorded it
        print(f"warning: the policy file does not record what it was trained on: {' and '.join(defaults)} "
              f"{'is the default' if len(defaults) == 1 else 'are the defaults'}; give "
              f"{' '.join(g + '=...' for g in CHOSEN if g not in given_keys())} as it was trained", file=sys.stderr)
    result = play(cfg, run_dir(), state=state, chosen=how)
    s = result.summary
    ended = ", ".join(f"{rule} {n}" for rule, n in s["ended_by"].items())
    log.info(f"{cfg.design.name} on {cfg.task.name}, {cfg.episodes} episodes: task performance {s['task_performance_mean']:.2f}, "
          f"crossed {s['gates_crossed_mean']:.2f}, missed {s['gates_missed_mean']:.2f}, crash rate {s['crash_rate']:.2f}; "
          f"episodes ended by {ended}")
    log.info("%s", result.episodes.to_string(index=False))
    print_written(run_dir())


if __name__ == "__main__":
    main()

"""`hexdesign-play`'s core: a kept policy (a policy.pt, or an MLflow run's) flown on a task, with the episode
statistics, figures of several episodes and an animation of one (`hexdesign.viz.flight`)."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.evaluation.flight import Flight, fly
from hexdesign.evaluation.performance import deterministic_policy
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.simulator import Simulator
from hexdesign.sim.state import END_RULES
from hexdesign.sim2real.export import load_policy_state
from hexdesign.viz.flight import animate_episode, mp4_available, plot_attitude, plot_motors, plot_paths


@dataclass
class PlayResult:
    flight: Flight
    episodes: pd.DataFrame  # one row per episode: crossed, missed, crashed, ended_by, duration_s, task_performance
    summary: dict
    files: list = field(default_factory=list)
    animation_s_per_frame: float | None = None


def load_policy(source: str, tracking_uri: str | None, n_motors: int, device: str, state: dict | None = None) -> tuple[ActorCritic, float]:
    """The policy as a one-run model (`state`: its file's contents, when the caller read them already), refused when its
    actions do not fit the airframe's motors."""
    state = load_policy_state(source, tracking_uri, field="policy") if state is None else state
    n = len([k for k in state if k.startswith("actor.weights.")])
    act_dim = state[f"actor.weights.{n - 1}"].shape[1]
    if act_dim != n_motors:
        raise ConfigError("design", f"the policy commands {act_dim} motors, the design has {n_motors}: give the design it was trained for")
    return ActorCritic.from_states([state]).to(device), float(state.get("obs_clip", 5.0)), state.get("trained_on")


def warn_if_flown_elsewhere(trained: dict | None, design: str, task: str) -> None:
    """One warning line when the policy was trained for another design or task (a legitimate test of robustness, or
    a mistake: the scores alone would not tell)."""
    if not trained:
        return
    other = [f"{k} {trained[k]!r} (flown: {v!r})" for k, v in (("design", design), ("task", task)) if trained.get(k) not in (None, v)]
    if other:
        print(f"warning: the policy was trained for {' and '.join(other)}", file=sys.stderr)


def episode_table(flight: Flight) -> pd.DataFrame:
    return pd.DataFrame({"episode": np.arange(flight.episodes), "gates_crossed": flight.crossed, "gates_missed": flight.missed,
                         "crashed": flight.crashed, "ended_by": flight.ended_by, "duration_s": flight.steps * flight.dt_s,
                         "task_performance": flight.task_performance})


def ended_by_counts(table: pd.DataFrame) -> dict[str, int]:
    """Episodes per rule that ended them: every rule of the simulator (0 where none did), then any that fired together."""
    counts = table.ended_by.value_counts()
    return {name: int(counts.get(name, 0)) for name in [*END_RULES, *sorted(set(counts.index) - set(END_RULES))]}


def play(cfg, out: Path, state: dict | None = None, chosen: dict | None = None) -> PlayResult:
    """Fly `cfg.episodes` episodes (cfg: `hexdesign.config.PlayConfig`), write episodes.csv, summary.json and
    the figures into `out`, and the animation unless `cfg.animation` is none. `state`: the policy file's contents when
    read already; `chosen`: where the design and the task came from ('command line', 'policy', 'default'), for
    summary.json (the app takes them from the policy's trained_on unless the command line names them)."""
    from hexdesign.files import write_csv, write_summary

    if cfg.animation == "mp4" and not mp4_available():  # refused before anything is flown or written
        raise ConfigError("animation", "mp4 needs ffmpeg, which is not installed (apt-get install ffmpeg): use animation=gif or auto")
    af = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed).airframe
    model, obs_clip, trained = load_policy(cfg.policy, cfg.tracking_uri, af.n_motors, cfg.sim.device, state)
    warn_if_flown_elsewhere(trained, cfg.design.name, cfg.task.name)
    sim = Simulator([af], np.zeros(cfg.episodes, int), cfg.task, cfg.motor, cfg.sim, seed=cfg.seed, domain_randomization=False)
    with torch.no_grad():
        flight = fly(sim, deterministic_policy(model, obs_clip), af.speed_min_rps, af.speed_max_rps)
    table = episode_table(flight)
    write_csv(table, out / "episodes.csv")
    files = [out / "episodes.csv",
             plot_paths(flight, cfg.task.gate_size_m, out / "paths.png", f"{cfg.design.name} on {cfg.task.name}, {Path(str(cfg.policy)).name}"),
             plot_attitude(flight, out / "attitude.png"),
             plot_motors(flight, cfg.animate_episode, af.speed_max_rps, out / "motors.png")]
    per_frame = None
    summary = {"policy": cfg.policy, "policy_trained_on": trained, "design": cfg.design.name, "task": cfg.task.name,
               **({f"{g}_chosen": chosen[g] for g in ("design", "task") if g in chosen} if chosen else {}),
               "episodes": cfg.episodes, "seed": cfg.seed,
               "task_performance_mean": float(table.task_performance.mean()), "gates_crossed_mean": float(table.gates_crossed.mean()),
               "gates_missed_mean": float(table.gates_missed.mean()), "crash_rate": float(table.crashed.mean()),
               "ended_by": ended_by_counts(table),
               "duration_s_mean": float(table.duration_s.mean())}
    if cfg.animation != "none":
        movie, frames, per_frame = animate_episode(flight, cfg.animate_episode, af, cfg.airframe, cfg.task.gate_size_m, out / "episode",
                                                   cfg.fps, cfg.playback_speed, cfg.max_frames, cfg.animation)
        files.append(movie)
        summary["animation"] = {"file": movie.name, "episode": cfg.animate_episode, "frames": frames, "fps": cfg.fps,
                                "seconds_per_frame": per_frame}
    files.append(write_summary(out, summary))
    return PlayResult(flight, table, summary, files, per_frame)

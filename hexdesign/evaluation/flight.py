"""Flights of a policy, step by step: what `hexdesign-play` draws and animates. Every environment of
the simulation flies its first episode; its states, commands and gates are kept until that episode ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hexdesign.sim.simulator import OBS_DIM, Simulator
from hexdesign.sim.state import END_TIME_LIMIT, end_reason


@dataclass
class Flight:
    """E episodes of up to T steps; arrays (E, T + 1, ...) hold the state before each step and after the
    last, (E, T, ...) what happened in each step. Past an episode's `steps` the rows repeat its last one."""

    dt_s: float
    pos: np.ndarray  # (E, T+1, 3) m, world
    quat: np.ndarray  # (E, T+1, 4) body to world, x y z w
    vel: np.ndarray  # (E, T+1, 3) m/s, world
    speed: np.ndarray  # (E, T+1, M) rotor speeds, rev/s
    gate: np.ndarray  # (E, T+1, 3) the centre of the gate flown to, world
    command: np.ndarray  # (E, T, M) rotor speed commands, rev/s
    action: np.ndarray  # (E, T, M) the policy's actions in [-1, 1]
    steps: np.ndarray  # (E,) steps of each episode, the last included
    crossed: np.ndarray  # (E,) gates crossed
    missed: np.ndarray  # (E,) gates missed
    crashed: np.ndarray  # (E,) the episode ended in a crash
    end: np.ndarray  # (E,) the rules that ended it (hexdesign.sim.state.END_* bits)

    @property
    def episodes(self) -> int:
        return len(self.steps)

    @property
    def task_performance(self) -> np.ndarray:
        """Per episode: crossed - 10 x missed (paper §III-D)."""
        return self.crossed - 10.0 * self.missed

    @property
    def ended_by(self) -> list[str]:
        """Per episode, the rule that ended it: time_limit, distance, tilt, non_finite ('+' between rules of one step)."""
        return [end_reason(b) for b in self.end]

    def time_s(self, episode: int) -> np.ndarray:
        return np.arange(int(self.steps[episode]) + 1) * self.dt_s


@torch.no_grad()
def fly(sim: Simulator, act, n_min: float, n_max: float, curriculum: float = 1.0) -> Flight:
    """Every environment of `sim` (one run) through its first episode under `act(obs (1, E, 15)) -> (1, E, M)`;
    commands are the actions mapped onto [n_min, n_max] rev/s as the simulator maps them."""
    sim.set_curriculum(curriculum)
    n = sim.num_envs
    state = lambda: [t.detach().cpu().numpy().copy() for t in (sim.pos, sim.quat, sim.vel, sim.speed, sim.gate)]
    states, actions = [state()], []
    finished = np.zeros(n, bool)
    steps = np.zeros(n, int)
    crossed, missed, crashed = np.zeros(n), np.zeros(n), np.zeros(n, bool)
    end = np.full(n, END_TIME_LIMIT, np.uint8)  # the loop flies the task's whole length: every episode has ended by its last step
    for t in range(sim.episode_steps):
        a = act(sim.obs.reshape(1, n, OBS_DIM)).reshape(n, -1).clamp(-1.0, 1.0)
        sim.step(a)
        actions.append(a.cpu().numpy().copy())
        done = sim.done.cpu().numpy().astype(bool)
        new = done & ~finished
        if new.any():
            crossed[new], missed[new] = sim.ep_crossed.cpu().numpy()[new], sim.ep_missed.cpu().numpy()[new]
            crashed[new] = sim.terminated.cpu().numpy().astype(bool)[new]
            end[new] = sim.ep_end.cpu().numpy()[new]
            steps[new] = t + 1
        now = state()
        for k, prev in enumerate(states[-1]):  # an ended episode keeps its last state (the simulator has reset it)
            now[k][finished | new] = prev[finished | new]
        states.append(now)
        finished |= new
        if finished.all():
            break
    steps[~finished] = len(actions)
    arr = lambda k: np.stack([s[k] for s in states], 1)
    action = np.stack(actions, 1)
    for e in range(n):  # an ended episode's later rows repeat its last one
        action[e, steps[e]:] = action[e, steps[e] - 1]
    return Flight(dt_s=sim.cfg.dt_s, pos=arr(0), quat=arr(1), vel=arr(2), speed=arr(3), gate=arr(4),
                  command=n_min + (action + 1.0) / 2.0 * (n_max - n_min), action=action, steps=steps,
                  crossed=crossed, missed=missed, crashed=crashed, end=end)

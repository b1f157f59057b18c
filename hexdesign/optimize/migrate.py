"""Convert a study written before the budget ledger into one the study engine resumes.

Studies from before the ledger (hexdesign.optimize.ledger, 2026-12-16) have trials tagged with their stage but
no slot, and no ledger rows; the engine refuses to resume them, since it could not tell which budget slots they
hold. The conversion copies the study, trial by trial and with the same numbers, into a new storage:

- every counted trial (COMPLETE or PRUNED, or FAIL with an `error`) gets the next slot of its stage, in trial
  order, written `done` in the ledger with its design and outcome: the stage's budget and its Sobol start
  resume where they were, and no design is evaluated again;
- a trial left RUNNING by a killed run ends FAIL `interrupted` (what resuming would have done);
- every completed trial gets the hover constraint (feasible or not, from its `feasible` tag) and, where it
  lacks one, its run-epochs from the stored evaluation protocol, so the study goes on with
  `optimizer.feasible_only` (constrained GP/TPE) and its cost counts the GPU-epochs spent before;
- a study that reached a CMA-ES stage is refused (its generations would have to be rebuilt);
- the study's own attributes (objective settings, reference score) are kept; the wall time of the legacy runs,
  which the old engine did not record, can be given (`--wall-s`, `--device`).

The source is only read. Usage:
  python -m hexdesign.optimize.migrate --storage sqlite:///old.db --study NAME --to sqlite:///new.db [--wall-s S --device NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from pathlib import Path

import optuna
from optuna.trial import FrozenTrial, TrialState

from hexdesign.errors import ConfigError
from hexdesign.optimize.fingerprint import ATTR
from hexdesign.optimize.ledger import Owner
from hexdesign.optimize.objective import Outcome
from hexdesign.optimize.study import CONSTRAINT, counts_in_budget, ledger_of, param_names


def run_epochs_of(settings: dict) -> int | None:
    """Run-epochs one feasible evaluation trains under the stored protocol (sequential halving: each stage's
    epochs times the runs alive in it); None when the settings do not say."""
    try:
        seeds = json.loads(settings["evaluation.seeds"])
        epochs, keep = json.loads(settings["evaluation.epochs"]), json.loads(settings["evaluation.keep"])
    except (KeyError, TypeError, ValueError):
        return None
    alive, total = seeds, 0
    for e, k in zip(epochs, keep):
        total += alive * e
        alive = k
    return int(total)


def migrate_legacy_study(storage: str, study_name: str, target: str, wall_s: float | None = None, device: str | None = None) -> dict:
    """Copy study `study_name` of `storage` into `target` with its ledger (see the module docstring); returns what
    was converted. Refuses a study that already has slots, and a target that already holds the study. A SQLite
    target must not exist yet: it is written beside and renamed into place when complete (never half a study)."""
    from hexdesign.optimize.storage import check_storage

    check_storage(storage, "--storage", must_exist=True)  # only read: a missing source is refused, never created
    check_storage(target, "--to")
    if target.startswith("sqlite:///"):
        path = Path(target.removeprefix("sqlite:///"))
        if path.exists():
            raise ConfigError("--to", f"{path} exists: give the converted study a new file")
        tmp = path.with_name(f".{path.name}.converting")
        tmp.unlink(missing_ok=True)
        try:
            done = _migrate(storage, study_name, f"sqlite:///{tmp}", wall_s, device)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return {**done, "target": target}
    return _migrate(storage, study_name, target, wall_s, device)


def _migrate(storage: str, study_name: str, target: str, wall_s: float | None, device: str | None) -> dict:
    try:
        src = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        raise ConfigError("--study", f"no study '{study_name}' in {storage}") from None
    trials = sorted(src.get_trials(deepcopy=False), key=lambda t: t.number)
    if any("slot" in t.user_attrs for t in trials):
        raise ConfigError("--study", f"study '{study_name}' in {storage} already has budget slots: it needs no conversion")
    cma = sorted({t.user_attrs["stage"] for t in trials if "generation" in t.user_attrs})
    if cma:  # its generations live in the ledger's write-once rows, which the old engine did not keep
        raise ConfigError("--study", f"study '{study_name}' has CMA-ES trials (stage {', '.join(cma)}): they cannot be converted; "
                                     "start the study anew")
    if study_name in {s.study_name for s in optuna.get_all_study_summaries(storage=target)}:
        raise ConfigError("--to", f"{target} already holds a study '{study_name}': give an empty storage")
    dst = optuna.create_study(study_name=study_name, storage=target, direction=src.direction)
    for k, v in src.user_attrs.items():
        dst.set_user_attr(k, v)
    per_eval = run_epochs_of(src.user_attrs.get(ATTR, {}))
    next_slot: dict[str, int] = defaultdict(int)
    slots, interrupted = [], 0
    for t in trials:
        user, system = dict(t.user_attrs), dict(t.system_attrs)
        state, value = t.state, t.value
        if state in (TrialState.RUNNING, TrialState.WAITING):
            state, value, interrupted = TrialState.FAIL, None, interrupted + 1
            user["interrupted"] = True
        if state in (TrialState.COMPLETE, TrialState.PRUNED):
            system[CONSTRAINT] = 0.0 if user.get("feasible", True) else 1.0
            if per_eval is not None and "run_epochs" not in user:
                user["run_epochs"] = per_eval if user.get("feasible", True) else 0
        slot = None
        if counts_in_budget(t) and user.get("stage"):
            slot = next_slot[user["stage"]]
            next_slot[user["stage"]] += 1
            user.update(slot=slot, claim=1)
        copy = FrozenTrial(number=t.number, state=state, value=value, datetime_start=t.datetime_start,
                           datetime_complete=t.datetime_complete or t.datetime_start, params=t.params, distributions=t.distributions,
                           user_attrs=user, system_attrs=system, intermediate_values=t.intermediate_values, trial_id=-1)
        dst.add_trial(copy)
        if slot is not None:
            slots.append((user, slot, t))
    ledger = ledger_of(dst, Owner.me(), grace_s=120.0)
    ids = {t.number: t._trial_id for t in dst.get_trials(deepcopy=False)}
    for user, slot, t in slots:
        xi = [t.params[n] for n in param_names(len(t.params))]
        outcome = Outcome(t.value, feasible=user.get("feasible", True), pruned=t.state == TrialState.PRUNED,
                          metrics={"run_epochs": user["run_epochs"]} if "run_epochs" in user else {},
                          error=user.get("error")).to_dict()
        outcome.update(trial_id=ids[t.number], number=t.number)
        ledger.add_done(user["stage"], slot, ids[t.number], {"xi": xi, "sampler": user.get("sampler", "legacy")}, outcome)
    ledger.once("feasible_only", lambda: True)  # every completed trial now carries the hover constraint
    if wall_s is not None:
        dst.set_user_attr("run_time:legacy", {"wall_s": round(float(wall_s), 1), "device": device or "unknown", "status": "LEGACY",
                                              "ended": max((t.datetime_complete or t.datetime_start).isoformat(timespec="seconds")
                                                           for t in trials) if trials else ""})
    return {"study": study_name, "trials": len(trials), "slots": dict(next_slot), "interrupted": interrupted, "target": target}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hexdesign.optimize.migrate", description=__doc__.split("\n\n")[0])
    p.add_argument("--storage", required=True, help="the legacy study's storage URL (only read)")
    p.add_argument("--study", required=True, help="the study's name")
    p.add_argument("--to", required=True, help="an empty storage URL for the converted study")
    p.add_argument("--wall-s", type=float, default=None, help="wall seconds the legacy runs took (for the study's cost)")
    p.add_argument("--device", default=None, help="the device they ran on")
    a = p.parse_args(argv)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        done = migrate_legacy_study(a.storage, a.study, a.to, a.wall_s, a.device)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"converted study '{done['study']}': {done['trials']} trials, slots per stage {done['slots']}, "
          f"{done['interrupted']} interrupted trials closed; now in {done['target']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

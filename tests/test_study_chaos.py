"""The chaos benchmark, short: 4 workers of one study, kill -9 (or Ctrl-C) at random instants and inside named
phases, each restarted; the storage must end with nothing lost, repeated, orphaned or overshot.
Against SQLite and a real PostgreSQL server; and the multi-fidelity variant (batches, pruners, rejections)."""

import pytest

from hexdesign.bench.chaos import Chaos, variant_phases
from hexdesign.optimize.faults import PHASES, REJECTION_PHASES
from tests.study_postgres import fresh_database, postgres_url  # noqa: F401


def _chaos(storage, out, how="kill", variant="stages", workers=4, kills=6, seed=0, evaluations=24, phases=None, random_until=0.4,
           tracking=True):
    # random kills early: a restarted worker needs seconds to reach its phase
    res = Chaos(storage, out, workers=workers, evaluations=evaluations, kills=kills, seed=seed, delay_s=0.3, heartbeat_s=1,
                log=lambda m: None, random_until=random_until, how=how, variant=variant, phases=phases, tracking=tracking).run(timeout_s=500)
    zeros = {k: res[k] for k in ("lost", "repeated", "orphaned", "overshoot", "unexpected_exits", "rejections_repeated", "rejections_lost",
                                 *(("mlflow_runs_left_running", "complete_without_finished_mlflow_run") if tracking else ()))}
    assert zeros == dict.fromkeys(zeros, 0), res
    per_stage = {"sobol": 10, "gp": 5, "cmaes": 9} if variant == "stages" else {"sobol": round(0.4 * evaluations),
                                                                                 "tpe": evaluations - round(0.4 * evaluations)}
    assert res["kills"] >= kills and res["per_stage"] == per_stage, res
    assert res["bad_interrupts"] == [], res  # with SIGINT: every worker ended by itself with exit code 130
    return res


# CI keeps two runs (each about 150 CPU-seconds of worker processes): kill -9 and Ctrl-C alternating on PostgreSQL,
# and the multi-fidelity variant on SQLite; each signal alone on SQLite is `slow`.
@pytest.mark.slow
def test_chaos_on_sqlite(tmp_path):
    _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path)


@pytest.mark.slow
def test_chaos_with_ctrl_c_on_sqlite(tmp_path):
    """The same with SIGINT (Ctrl-C, `timeout -s INT`): the interrupted workers clean up themselves (slots released,
    bookkeeping best-effort) and must exit 130 within a minute, at random instants and inside every named phase."""
    _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path, how="int")


def test_chaos_with_kill_9_and_ctrl_c_on_postgresql(tmp_path, fresh_database):  # noqa: F811  (the fixture, imported)
    """kill -9 and SIGINT alternate (the first chosen by the seed): each SIGINT'd worker must exit 130 by itself."""
    res = _chaos(fresh_database, tmp_path, how="mixed")
    assert set(res["kills_by_signal"]) == {"kill -9", "SIGINT"}, res


def test_chaos_of_a_multi_fidelity_study_with_rejections_on_sqlite(tmp_path):
    """Batches of 3 trained through halving boundaries under two pruners, with feasible_only rejecting draws that
    cannot hover: kills inside `rung` and `reject` too. Pruned designs count in the budget like complete ones."""
    res = _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path, variant="multifidelity", workers=3, kills=6, seed=2)
    assert res["pruned"] > 0 and res["rejected_draws_told"] > 0, res  # the Sobol stage's (90 % cannot hover) and TPE's
    assert res["phases_killed"], res


def test_chaos_with_kill_9_inside_each_phase_of_a_rejected_sobol_draw(tmp_path):
    """kill -9 at the Sobol slots' rejected draws (90 % of the space cannot hover): after reserving the index, after
    writing its trial, after recording it, halfway through telling it; 2 workers, each kill's restart armed at one of
    them. Every rejected draw ends told once (rejections_repeated, rejections_lost 0), beside the usual verdict."""
    res = _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path, variant="multifidelity", workers=2, kills=8, evaluations=16,
                 phases=REJECTION_PHASES, random_until=0.2, tracking=False)
    assert res["rejected_draws_told"] > 0 and res["phases_killed"], res
    assert set(res["phases_killed"]) | set(res["phases_not_reached"]) <= set(REJECTION_PHASES), res


def test_each_variant_is_killed_in_the_phases_its_workers_pass():
    assert set(variant_phases("stages")) | set(variant_phases("multifidelity")) == set(PHASES)
    assert "generation" not in variant_phases("multifidelity") and {"rung", "reject"} <= set(variant_phases("multifidelity"))
    with pytest.raises(ValueError, match="variant must be one of"):
        Chaos("sqlite://", "/tmp", 1, 12, 0, 0, 0.0, 1, variant="nope")
    assert set(REJECTION_PHASES) <= set(variant_phases("multifidelity")) and not set(REJECTION_PHASES) & set(variant_phases("stages"))
    with pytest.raises(ValueError, match="never pass"):
        Chaos("sqlite://", "/tmp", 1, 12, 0, 0, 0.0, 1, variant="stages", phases=("rejection",))


def test_a_spare_worker_waits_at_the_start_gate_and_takes_its_arming_from_it(tmp_path):
    """The chaos benchmark's restarts are spares held at faults.start_gate: waiting until released, then armed
    with the phase the gate file names (none when it is empty); without HEXDESIGN_START_GATE the gate is open."""
    import os
    import subprocess
    import sys
    import time

    code = "from hexdesign.optimize.faults import start_gate; import os; start_gate(); print(os.environ.get('HEXDESIGN_PAUSE_AT'))"
    for arming in ("tell:1", ""):
        gate = tmp_path / f"gate{arming[:4]}"
        env = {k: v for k, v in os.environ.items() if k != "HEXDESIGN_PAUSE_AT"} | {"HEXDESIGN_START_GATE": str(gate)}
        proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        while not (tmp_path / f"{gate.name}.ready").exists():
            assert time.time() < deadline and proc.poll() is None
            time.sleep(0.05)
        time.sleep(0.5)
        assert proc.poll() is None  # held
        gate.write_text(arming)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0 and out.strip() == (arming or "None")
    env = {k: v for k, v in os.environ.items() if k not in ("HEXDESIGN_PAUSE_AT", "HEXDESIGN_START_GATE")}
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60).stdout.strip() == "None"

"""The chaos benchmark, short: 4 workers of one study, kill -9 (or Ctrl-C) at random instants and inside named
phases, each restarted; the storage must end with nothing lost, repeated, orphaned or overshot.
Against SQLite and a real PostgreSQL server."""


from hexdesign.bench.chaos import Chaos
from tests.study_postgres import fresh_database, postgres_url  # noqa: F401


def _chaos(storage, out, how="kill"):
    res = Chaos(storage, out, workers=4, evaluations=24, kills=6, seed=0, delay_s=0.3, heartbeat_s=1, log=lambda m: None,
                random_until=0.4, how=how).run(timeout_s=500)  # random kills early: a restarted worker needs seconds to reach its phase
    zeros = {k: res[k] for k in ("lost", "repeated", "orphaned", "overshoot", "unexpected_exits",
                                 "mlflow_runs_left_running", "complete_without_finished_mlflow_run")}
    assert zeros == dict.fromkeys(zeros, 0), res
    assert res["kills"] >= 6 and res["per_stage"] == {"sobol": 10, "gp": 5, "cmaes": 9}, res
    assert res["bad_interrupts"] == [], res  # with SIGINT: every worker ended by itself with exit code 130
    return res


def test_chaos_on_sqlite(tmp_path):
    _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path)


def test_chaos_with_ctrl_c_on_sqlite(tmp_path):
    """The same with SIGINT (Ctrl-C, `timeout -s INT`): the interrupted workers clean up themselves (slots released,
    bookkeeping best-effort) and must exit 130 within a minute, at random instants and inside every named phase."""
    _chaos(f"sqlite:///{tmp_path}/study.db", tmp_path, how="int")


def test_chaos_on_postgresql(tmp_path, fresh_database):  # noqa: F811  (the fixture, imported)
    _chaos(fresh_database, tmp_path)

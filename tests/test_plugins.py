import json
import time


def test_user_config_directories_join_the_search_path(tmp_path, monkeypatch):
    from hexdesign.checked_config import app_config
    from hexdesign.design.inspection import inspect_airframe

    (tmp_path / "design").mkdir()
    (tmp_path / "design" / "wide_planar.yaml").write_text(
        "defaults:\n  - planar\n  - _self_\n\nname: wide_planar\nr_m: 0.22\n")
    monkeypatch.setenv("HEXDESIGN_CONFIG_PATH", str(tmp_path))
    inspect_airframe(app_config("inspect", ["design=wide_planar"]), tmp_path / "run")
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["design"] == "wide_planar"
    assert abs(sum(v * v for v in s["motors"][0]["position_m"]) ** 0.5 - 0.22) < 1e-9


def _sleep_then(seconds, value):
    import time

    time.sleep(seconds)
    if value is None:
        raise RuntimeError("the evaluation raised")
    return value


def test_a_launcher_job_killed_before_its_result_is_an_interrupted_outcome_and_one_that_raised_a_failure(tmp_path, monkeypatch):
    """hydra-submitit-launcher gathers `[job.results()[0] for job in jobs]`: a killed job would raise there and
    take the batch's other results with it. The sweeper gets one outcome per job instead."""
    import submitit
    from hydra.core.utils import JobReturn, JobStatus

    from hydra_plugins.hexdesign_sweeper.sweeper import LauncherObjective

    monkeypatch.setattr(submitit.core.core.Job, "_results_timeout_s", 1)  # how long submitit waits for a result file that never comes

    def job_return(value):
        r = JobReturn()
        r.status, r.return_value = JobStatus.COMPLETED, value
        return r

    class KillingLauncher:  # what the submitit launchers do, with job 0 killed by a signal mid-evaluation
        def launch(self, batch, initial_job_idx):
            executor = submitit.LocalExecutor(folder=tmp_path / "jobs")
            executor.update_parameters(timeout_min=5)
            done = {"value": 3.0, "feasible": True}
            jobs = [executor.submit(_sleep_then, s, v) for s, v in ((60, done), (0, done), (0, None))]
            deadline = time.time() + 60
            while not jobs[0].paths.stdout.exists() and time.time() < deadline:  # the job has started
                time.sleep(0.1)
            jobs[0]._process.kill()
            return [job_return(r) if isinstance(r, dict) else r for r in (j.results()[0] for j in jobs)]

    class Sweeper:
        launcher = KillingLauncher()

        def validate_batch_is_legal(self, batch):
            pass

    outcomes = LauncherObjective(Sweeper(), [], dim=2).evaluate([[0.1, 0.2]] * 3)
    assert [o.interrupted for o in outcomes] == [True, False, False]
    assert outcomes[0].value is None and "INTERRUPTED" in outcomes[0].error
    assert outcomes[1].value == 3.0 and outcomes[1].error is None
    assert outcomes[2].value is None and "the evaluation raised" in outcomes[2].error

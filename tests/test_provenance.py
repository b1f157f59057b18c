"""Which software produced a result (hexdesign/provenance.py): recorded everywhere, compared on a study's resume."""

import importlib.metadata as md
import logging
import subprocess
from pathlib import Path

import optuna
import pandas as pd
import pytest

import hexdesign
from hexdesign import provenance
from hexdesign.errors import ConfigError
from hexdesign.optimize.fingerprint import SOFTWARE, study_software
from tests.study_postgres import fresh_database, postgres_url  # noqa: F401 - fixtures


def test_the_record_names_the_installed_versions_and_the_checkouts_commit():
    sw = provenance.software()
    for name in ("torch", "optuna", "numpy", "warp-lang", "torchrl"):
        assert sw[name] == md.version(name), name
    assert sw["hexdesign"] == hexdesign.__version__
    root = Path(hexdesign.__file__).resolve().parents[1]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    if len(head) == 40:  # a checkout (a wheel has no commit)
        assert sw["git"].removesuffix("+dirty") == head


def test_the_id_changes_with_every_version_and_never_with_the_commit():
    sw = {**provenance.software(), "git": "a" * 40}
    sid = provenance.software_id(sw)
    assert provenance.software_id({**sw, "git": "b" * 40 + "+dirty"}) == sid and provenance.differences(sw, {**sw, "git": "c"}) == []
    for name in [k for k in sw if k != "git"]:
        other = {**sw, name: sw[name] + ".post1"}
        assert provenance.software_id(other) != sid, name
        assert provenance.differences(sw, other) == [f"{name} {sw[name]} -> {sw[name]}.post1"]
    dropped = {k: v for k, v in sw.items() if k != "cma"}
    assert provenance.differences(sw, dropped) == [f"cma {sw['cma']} -> (absent)"]


def _overrides(tmp_path, budget, *extra):
    return ["experiment=analytic", "tracking=none", f"optimizer.storage=sqlite:///{tmp_path}/study.db",
            f"optimizer.stages=[{{name: sobol, kind: sobol, budget: {budget}}}]", *extra]


def _run(tmp_path, run, budget, *extra):
    from hexdesign.checked_config import app_config
    from hexdesign.optimize.run import run_study

    return run_study(app_config("optimize", _overrides(tmp_path, budget, *extra)), tmp_path / run)


def test_a_study_resumed_under_other_versions_names_them_and_each_trial_names_its_set(tmp_path, monkeypatch, caplog):
    """An upgrade between two visits of a long study: the resume warns with every changed package, goes on, and the
    trials of each visit stay told apart (history.csv's software column, the summary's software_sets)."""
    real = provenance.software()
    first = _run(tmp_path, "run1", 3).summary
    assert first["software"] == real and list(first["software_sets"]) == [provenance.software_id(real)]
    upgraded = {**real, "torch": "99.0", "optuna": "0.1"}
    monkeypatch.setattr(provenance, "software", lambda: upgraded)
    with caplog.at_level(logging.WARNING):
        again = _run(tmp_path, "run2", 5).summary
    warned = [r.getMessage() for r in caplog.records if "other package versions" in r.getMessage()]
    assert len(warned) == 1 and f"optuna {real['optuna']} -> 0.1" in warned[0] and f"torch {real['torch']} -> 99.0" in warned[0]
    assert set(again["software_sets"]) == {provenance.software_id(real), provenance.software_id(upgraded)}
    assert {k: v for k, v in again["software_sets"][provenance.software_id(upgraded)].items() if k != "first_used"} == upgraded
    hist = pd.read_csv(tmp_path / "run2" / "history.csv")
    assert list(hist["software"]) == [provenance.software_id(real)] * 3 + [provenance.software_id(upgraded)] * 2
    caplog.clear()
    with caplog.at_level(logging.WARNING):  # the same set again: a known one, nothing to say
        _run(tmp_path, "run3", 6)
    assert not [r for r in caplog.records if "other package versions" in r.getMessage()]


def test_refuse_stops_a_resume_under_other_versions_before_anything_is_recorded(tmp_path, monkeypatch):
    _run(tmp_path, "run1", 3)
    study = lambda: optuna.load_study(study_name="analytic", storage=f"sqlite:///{tmp_path}/study.db")
    before = ([(t.number, t.state, t.value) for t in study().get_trials()], dict(study().user_attrs))
    older = {**provenance.software(), "numpy": "0.0.1"}
    monkeypatch.setattr(provenance, "software", lambda: older)
    with pytest.raises(ConfigError) as refused:
        _run(tmp_path, "run2", 6, "optimizer.on_software_change=refuse")
    assert refused.value.field == "optimizer.on_software_change" and "-> 0.0.1" in str(refused.value)
    assert ([(t.number, t.state, t.value) for t in study().get_trials()], dict(study().user_attrs)) == before
    assert not (tmp_path / "run2" / "summary.json").exists() and not (tmp_path / "run2" / "history.csv").exists()
    assert len([k for k in before[1] if k.startswith(SOFTWARE)]) == 1 and len(study_software(study())) == 1


def test_a_new_study_under_refuse_just_records_its_set(tmp_path):
    s = _run(tmp_path, "run1", 2, "optimizer.on_software_change=refuse").summary
    assert list(s["software_sets"]) == [provenance.software_id(provenance.software())]


def test_an_unknown_policy_is_refused_by_name(tmp_path):
    from hexdesign.checked_config import app_config

    with pytest.raises(ConfigError) as bad:
        app_config("optimize", _overrides(tmp_path, 2, "optimizer.on_software_change=maybe"))
    assert bad.value.field == "optimizer.on_software_change" and "'maybe'" in str(bad.value)



@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_workers_starting_together_record_one_set_and_none_fails(tmp_path, backend, request):
    """Eight workers open a new study at the same instant and each records its (same) package set: concurrent inserts
    of one attribute key meet its unique constraint, which optuna's set_user_attr takes as written by the other."""
    import threading

    from hexdesign.optimize.fingerprint import check_same_software

    storage = f"sqlite:///{tmp_path}/s.db" if backend == "sqlite" else request.getfixturevalue("fresh_database")
    optuna.create_study(study_name="s", storage=storage)
    studies = [optuna.load_study(study_name="s", storage=storage) for _ in range(8)]
    gate, errors, ids = threading.Barrier(8), [], []

    def worker(study):
        gate.wait()
        try:
            ids.append(check_same_software(study, "refuse", storage))
        except Exception as e:  # noqa: BLE001 - collected, the test fails on any
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(s,)) for s in studies]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert not errors and len(set(ids)) == 1 and list(study_software(studies[0])) == ids[:1]

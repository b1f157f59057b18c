"""optimizer.feasible_only: every stage proposes only designs that pass the hover check; rejected draws
are recorded but never evaluated, counted in a budget or taken as the best; feasible_only=false keeps
the old behaviour; impossible settings are refused naming the field."""

import threading
from collections import Counter

import numpy as np
import pytest
from optuna.trial import TrialState

from hexdesign.errors import ConfigError
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import AnalyticObjective
from hexdesign.optimize.study import CONSTRAINT, StudyRunner, sobol_point
from tests.study_postgres import fresh_database, postgres_url  # noqa: F401

HALF = 0.5  # designs with xi[0] below this cannot 'hover': half the space


class Seen(AnalyticObjective):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen = []

    def evaluate(self, xs, names=None):
        self.seen += [np.asarray(x, float) for x in xs]
        return super().evaluate(xs)


def make(tmp_path, stages, feasible_only=True, batch=1, objective=None, name="s", max_rejections=1000, storage=None):
    cfg = OptimizerConfig(stages=[StageConfig(**s) for s in stages], storage=storage or f"sqlite:///{tmp_path}/o.db", study_name=name,
                          batch_size=batch, feasible_only=feasible_only, max_rejections=max_rejections)
    return StudyRunner(objective or Seen(dim=3, infeasible_below=HALF), cfg, 3, heartbeat_s=1)


ALL_KINDS = [{"name": "sobol", "kind": "sobol", "budget": 6}, {"name": "rand", "kind": "random", "budget": 5},
             {"name": "tpe", "kind": "tpe", "budget": 5, "n_startup": 2}, {"name": "gp", "kind": "gp", "budget": 5, "n_startup": 2},
             {"name": "cmaes", "kind": "cmaes", "budget": 6, "popsize": 3, "sigma0": 0.4}]


def rejected_on_slots(r, stage):
    return sum((s.design or {}).get("rejected_before", 0) for s in r.ledger.slots(stage).values())


@pytest.mark.parametrize("batch", [1, 2])
def test_no_infeasible_design_is_evaluated_or_counted(tmp_path, batch):
    obj = Seen(dim=3, infeasible_below=HALF)
    r = make(tmp_path, ALL_KINDS, objective=obj, batch=batch)
    r.run()
    assert obj.seen and all(x[0] >= HALF for x in obj.seen)  # nothing that cannot hover was ever trained
    for s in ALL_KINDS:
        counted = r.counted(s["name"])
        assert len(counted) == s["budget"]  # rejected draws take no budget
        assert all(t.params["x00"] >= HALF and t.user_attrs["feasible"] for t in counted)
    assert r.best().params["x00"] >= HALF
    assert sum(rejected_on_slots(r, s["name"]) for s in ALL_KINDS) > 5  # the rejections happened, and are on record
    all_trials = r.study.get_trials(deepcopy=False)
    rejected = [t for t in all_trials if t.user_attrs.get("rejected")]
    assert rejected and all(t.state == TrialState.COMPLETE and t.system_attrs[CONSTRAINT] == 1.0 and t.params["x00"] < HALF
                            for t in rejected)  # GP and TPE were told the infeasible points as constraint violations
    assert all(t.system_attrs.get(CONSTRAINT) == 0.0 for t in all_trials if t.state == TrialState.COMPLETE and not t.user_attrs.get("rejected"))
    assert not {t.number for t in rejected} & {t.number for t in r.trials()}
    report = r.search_report()
    assert report["n_rejected"] == {s["name"]: rejected_on_slots(r, s["name"]) for s in ALL_KINDS}


def test_feasible_only_false_keeps_the_old_behaviour(tmp_path):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 8}]
    obj = Seen(dim=3, infeasible_below=HALF)
    r = make(tmp_path, stages, feasible_only=False, objective=obj)
    r.run()
    counted = r.counted("sobol")
    assert [[t.params[n] for n in r.names] for t in counted] == [sobol_point(3, 0, k) for k in range(8)]  # slot k is point k
    assert any(x[0] < HALF for x in obj.seen) and any(not t.user_attrs["feasible"] for t in counted)
    assert not [t for t in r.study.get_trials(deepcopy=False) if CONSTRAINT in t.system_attrs]


def test_feasible_sobol_points_are_the_sequence_without_the_infeasible_ones(tmp_path):
    r = make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 6}])
    r.run()
    feasible = [p for p in (sobol_point(3, 0, k) for k in range(64)) if p[0] >= HALF][:6]
    assert [[t.params[n] for n in r.names] for t in r.counted("sobol")] == feasible


def killed_then_resumed(tmp_path, monkeypatch, stages, phase: str, nth: int, storage=None):
    """The study killed at the nth arrival at `phase`, then run to its end by a new worker (returned)."""
    import hexdesign.optimize.study as study_mod
    from tests.test_study_lifecycle import Killed, kill_at

    kill_at(monkeypatch, phase, nth)
    with pytest.raises(Killed):
        make(tmp_path, stages, storage=storage).run()
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    r = make(tmp_path, stages, storage=storage)
    r.run()
    return r


@pytest.mark.parametrize("nth", [1, 2, 3, 5])
def test_a_worker_killed_after_drawing_a_sobol_point_loses_no_point(tmp_path, monkeypatch, nth):
    """Killed between drawing its slot's point and storing it (`ask`), a retry draws the same point: the study
    evaluates the feasible sequence an uninterrupted one evaluates, no index burned."""
    stages = [{"name": "sobol", "kind": "sobol", "budget": 6}]
    r = killed_then_resumed(tmp_path, monkeypatch, stages, "ask", nth)
    ks = [k for k in range(64) if sobol_point(3, 0, k)[0] >= HALF][:6]
    assert [[t.params[n] for n in r.names] for t in r.counted("sobol")] == [sobol_point(3, 0, k) for k in ks]
    assert rejected_on_slots(r, "sobol") == ks[-1] + 1 - 6  # every infeasible index before them, each counted once


@pytest.mark.parametrize("kind,nth", [("tpe", 1), ("tpe", 3), ("gp", 1)])
def test_a_worker_killed_while_telling_a_rejection_leaves_no_trial_running(tmp_path, monkeypatch, kind, nth):
    """Killed between tagging a suggestion rejected and completing it (`reject`), the trial is RUNNING and rejected:
    the resumed study ends it FAIL `interrupted` like any trial of a dead worker, and fills its budget exactly. (The GP
    starts from one Sobol point: after two, whose rejected draws it is told, it proposed no point that cannot hover.)"""
    stages = [{"name": "s", "kind": kind, "budget": 5, "n_startup": 0 if kind == "tpe" else 1}]
    r = killed_then_resumed(tmp_path, monkeypatch, stages, "reject", nth)
    trials = r.study.get_trials(deepcopy=False)
    assert not [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    assert [t.state for t in trials if t.user_attrs.get("rejected") and t.user_attrs.get("interrupted")] == [TrialState.FAIL]
    assert len(r.counted("s")) == 5 and all(t.params["x00"] >= HALF for t in r.counted("s"))


def test_concurrent_workers_never_draw_one_sobol_index_twice(tmp_path):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 16}]
    obj = Seen(dim=3, infeasible_below=HALF)
    runners = [make(tmp_path, stages, objective=obj) for _ in range(4)]
    threads = [threading.Thread(target=r.run) for r in runners]
    [t.start() for t in threads]
    [t.join(120) for t in threads]
    slots = runners[0].ledger.slots("sobol")
    indices = [s.design["sobol_index"] for s in slots.values()]
    assert len(slots) == 16 and len(set(indices)) == 16
    assert len(runners[0].counted("sobol")) == 16 and len(obj.seen) == 16


def test_cmaes_resampling_is_deterministic_and_replayed(tmp_path):
    stages = [{"name": "cmaes", "kind": "cmaes", "budget": 12, "popsize": 4, "sigma0": 0.4}]

    def designs(sub):
        (tmp_path / sub).mkdir()
        r = make(tmp_path / sub, stages)
        r.run()
        return r, [[t.params[n] for n in r.names] for t in r.counted("cmaes")]

    r, a = designs("a")
    _, b = designs("b")
    assert a == b and all(x[0] >= HALF for x in a)
    assert rejected_on_slots(r, "cmaes") > 0
    gens = [r.ledger.read_once(f"cmaes_gen:cmaes:{g}") for g in range(3)]
    assert all(sum(g["rejected"]) == g["redrawn"] for g in gens)


def test_a_design_space_that_cannot_hover_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigError, match="cannot hover") as e:
        make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 3}], objective=Seen(dim=3, infeasible_below=2.0))
    assert e.value.field == "optimizer.feasible_only"
    assert not (tmp_path / "o.db").exists()


@pytest.mark.parametrize("kind", ["sobol", "random", "gp", "cmaes"])
def test_a_stage_whose_bounded_tries_find_nothing_stops_naming_the_field(tmp_path, kind):
    r = make(tmp_path, [{"name": "s", "kind": kind, "budget": 3, "popsize": 2}], max_rejections=20)
    r.feasible_design = lambda xi: False
    with pytest.raises(ConfigError, match="drew 20 designs") as e:
        r.run()
    assert e.value.field == "optimizer.max_rejections"


def test_an_objective_without_a_hover_check_needs_feasible_only_off(tmp_path):
    class NoCheck:
        def evaluate(self, xs, names=None):
            return AnalyticObjective(dim=3).evaluate(xs)

    with pytest.raises(ConfigError, match="no hover check") as e:
        make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 2}], objective=NoCheck())
    assert e.value.field == "optimizer.feasible_only"
    make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 2}], objective=NoCheck(), feasible_only=False).run()


def test_a_study_keeps_the_setting_it_was_started_with(tmp_path, caplog):
    stages = [{"name": "sobol", "kind": "sobol", "budget": 3}]
    make(tmp_path, stages, feasible_only=False).run()
    r = make(tmp_path, stages + [{"name": "gp", "kind": "gp", "budget": 2}])
    assert not r.feasible_only and "started with optimizer.feasible_only=false" in caplog.text
    r.run()
    assert len(r.counted("gp")) == 2


def test_the_app_refuses_a_space_that_cannot_hover_in_one_line(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}:{root / 'plugins'}", "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.optimize", "experiment=analytic", "tracking=none",
                        "objective.infeasible_below=2.0", "optimizer.max_rejections=50", f"optimizer.storage=sqlite:///{tmp_path}/s.db",
                        f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and r.stderr.startswith("error: optimizer.feasible_only: none of 50")
    assert not (tmp_path / "s.db").exists()


class BreaksAbove(Seen):
    """A plugin encoding whose layout() raises in part of the space: its hover check raises there too."""

    def feasible_design(self, xi) -> bool:
        if xi[0] > 0.6:
            raise ValueError("the lab's decoding cannot place motors here")
        return super().feasible_design(xi)


def test_a_design_that_fails_to_build_is_no_reason_to_refuse_the_study(tmp_path):
    """The start-up probe (can anything hover?) raised on its first random point, so a study over an encoding whose
    layout() breaks somewhere was refused whole, not one failed evaluation per such proposal as README says."""
    r = make(tmp_path, [{"name": "sobol", "kind": "sobol", "budget": 4}], objective=BreaksAbove(dim=3, infeasible_below=0.2))
    r.run()
    assert len(r.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) >= 4


def test_a_study_goes_on_with_its_stages_and_may_add_more_but_not_others(tmp_path):
    """`experiment=analytic optimizer=tpe` after `experiment=analytic` put a TPE stage at index 0 of the same study:
    its Sobol start drew the old Sobol stage's points and the study stopped with a traceback (a newcomer's audit)."""
    sobol = {"name": "sobol", "kind": "sobol", "budget": 3}
    make(tmp_path, [sobol]).run()
    with pytest.raises(ConfigError) as e:
        make(tmp_path, [{"name": "tpe", "kind": "tpe", "budget": 3, "n_startup": 2}])
    assert e.value.field == "optimizer.stages" and "started with the stages sobol (sobol); this run has tpe (tpe)" in str(e.value)
    with pytest.raises(ConfigError):
        make(tmp_path, [{**sobol, "kind": "random"}])  # the same name, another kind
    grown = make(tmp_path, [{**sobol, "budget": 4}, {"name": "rand", "kind": "random", "budget": 2}])  # a budget, a stage after
    grown.run()
    assert len(grown.feasible()) == 6
    with pytest.raises(ConfigError) as e:  # the added stage keeps its kind (a later run made it TPE: one budget, two samplers)
        make(tmp_path, [sobol, {"name": "rand", "kind": "tpe", "budget": 2}])
    assert e.value.field == "optimizer.stages[1]" and "stage 'rand' was added to study 's' as random at stages[1]" in str(e.value)
    make(tmp_path, [sobol, {"name": "rand", "kind": "random", "budget": 3}])  # as it was added: fine


# ---------------------------------------------------------------------- the Sobol and random stages' rejected draws
SOBOL_RANDOM = [{"name": "sobol", "kind": "sobol", "budget": 6}, {"name": "rand", "kind": "random", "budget": 5}]
DRAWN_IN_SLOT = ("QMCSampler", "RandomSampler")  # the samplers of a slot's own point (a model's suggestion is another)


def assert_rejections_once(r, stages):
    """Every rejected draw of a Sobol or random slot is exactly one trial, told like a model stage's rejection, and
    nothing else: none RUNNING, none FAIL and `rejected`, none counted; each done slot's draws 0..rejected_before-1 are
    there, and no Sobol index is both rejected and evaluated, or rejected twice. Returns the rejected trials by stage."""
    from hexdesign.optimize.study import slot_seed

    trials = r.study.get_trials(deepcopy=False)
    assert not [t.number for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    drawn = [t for t in trials if "draw" in t.user_attrs]  # trials written for a slot's rejected draw
    rejected = [t for t in drawn if t.user_attrs.get("rejected")]
    assert all(t.state == TrialState.FAIL and t.user_attrs.get("interrupted") for t in drawn if t not in rejected)  # lost the record
    keys = [(t.user_attrs["stage"], t.user_attrs["slot"], t.user_attrs["draw"]) for t in rejected]
    assert len(keys) == len(set(keys)), sorted(keys)  # never two
    assert all(t.state == TrialState.COMPLETE and t.user_attrs["feasible"] is False and t.system_attrs[CONSTRAINT] == 1.0
               and t.params["x00"] < HALF for t in rejected)
    by_stage = {}
    for i, st in enumerate(stages):
        mine = [t for t in rejected if t.user_attrs["stage"] == st["name"]]
        by_stage[st["name"]] = mine
        counted = {t.number for t in r.counted(st["name"])}
        assert not counted & {t.number for t in mine}
        indices = []
        for s in r.ledger.slots(st["name"]).values():
            if s.state != "done" or s.design is None or s.design["sampler"] not in DRAWN_IN_SLOT:
                continue
            draws = sorted(t.user_attrs["draw"] for t in mine if t.user_attrs["slot"] == s.slot)
            assert draws == list(range(s.design["rejected_before"])), (st["name"], s.slot, draws)  # never none
            indices += [s.design.get("sobol_index")] if "sobol_index" in s.design else []
        for t in mine:
            xi = [t.params[n] for n in r.names]
            assert t.user_attrs["sampler"] in DRAWN_IN_SLOT
            if t.user_attrs["sampler"] == "QMCSampler":
                indices.append(t.user_attrs["sobol_index"])
                assert xi == sobol_point(3, st.get("seed", 0) + i, t.user_attrs["sobol_index"])
            else:  # the slot's own generator, draw by draw
                rng = np.random.default_rng(slot_seed(st.get("seed", 0), i, t.user_attrs["slot"]))
                assert xi == [rng.random(3).tolist() for _ in range(t.user_attrs["draw"] + 1)][-1]
        assert len(indices) == len(set(indices))  # each Sobol index evaluated or rejected, once
        if st["kind"] in ("sobol", "random"):
            assert len(mine) == r.search_report()["n_rejected"][st["name"]]  # the summary counts what is stored
    return by_stage


def story(r, keep=("stage", "slot", "draw", "sampler", "sobol_index", "rejected", "feasible", "rejected_before")):
    """The study's trials as a rerun must repeat them: number, state, point, value and tags (not who drew them)."""
    return [(t.number, t.state, tuple(t.params[n] for n in sorted(t.params)), t.value,
             tuple((k, t.user_attrs[k]) for k in keep if k in t.user_attrs), t.system_attrs.get(CONSTRAINT))
            for t in r.study.get_trials(deepcopy=False)]


def test_sobol_and_random_stages_tell_their_rejected_draws_as_a_model_stage_does(tmp_path):
    """Each draw of a Sobol or random slot that cannot hover is a COMPLETE trial, `rejected`, infeasible, constraint 1,
    the worst feasible value so far (as _reject), tagged with its stage, sampler, slot, draw and Sobol index: the GP
    stage after them is told it. Never counted, best, in history.csv or the evaluations of the summary."""
    from hexdesign.optimize.history import history_frame

    stages = SOBOL_RANDOM + [{"name": "gp", "kind": "gp", "budget": 3, "n_startup": 0}]
    r = make(tmp_path, stages)
    r.run()
    rejected = assert_rejections_once(r, stages)
    assert len(rejected["sobol"]) > 0 and len(rejected["rand"]) > 0
    infeasible = [k for k in range(64) if sobol_point(3, 0, k)[0] < HALF]
    last = max(s.design["sobol_index"] for s in r.ledger.slots("sobol").values())
    assert [t.user_attrs["sobol_index"] for t in rejected["sobol"]] == [k for k in infeasible if k < last]  # in order
    trials = r.study.get_trials(deepcopy=False)
    for t in rejected["sobol"] + rejected["rand"]:  # the value rule of _reject: the worst feasible value told before it
        before = [u.value for u in trials if u.number < t.number and u.state == TrialState.COMPLETE and u.user_attrs.get("feasible")
                  and not u.user_attrs.get("rejected")]
        assert t.value == (min(before) if before else 0.0)
    assert {s["name"]: len(r.counted(s["name"])) for s in stages} == {s["name"]: s["budget"] for s in stages}
    assert not r.best().user_attrs.get("rejected") and len(history_frame(r)) == 14
    gp_saw = r.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))  # what optuna's constrained GP fits
    assert {t.number for t in rejected["sobol"] + rejected["rand"]} <= {t.number for t in gp_saw if t.system_attrs[CONSTRAINT] == 1.0}


@pytest.mark.parametrize("batch", [1, 2])
def test_the_same_study_run_again_tells_the_same_rejections(tmp_path, batch):
    stages = SOBOL_RANDOM + [{"name": "cmaes", "kind": "cmaes", "budget": 4, "popsize": 2, "sigma0": 0.3}]
    runs = []
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        r = make(tmp_path / sub, stages, batch=batch)
        r.run()
        assert_rejections_once(r, stages)
        runs.append(story(r))
    assert runs[0] == runs[1]


REJECTION_KILLS = [(p, n) for p in ("rejection", "rejection_trial", "rejection_recorded", "rejection_tell") for n in (1, 2, 4, 7)]


@pytest.mark.parametrize("phase,nth,backend", [(p, n, "sqlite") for p, n in REJECTION_KILLS + [("ask", 2), ("ask", 8), ("created", 2),
                                                                                              ("claim", 2)]] +
                         [(p, 4, "postgresql") for p in ("rejection_trial", "rejection_recorded", "rejection_tell")])
def test_a_worker_killed_at_any_instant_of_a_rejected_draw_leaves_it_told_once(tmp_path, monkeypatch, request, phase, nth, backend):
    """Killed after reserving a Sobol index (or drawing a random point) that cannot hover, after writing its trial,
    after recording it, halfway through telling it, or after it (`ask`, `created`): the resumed study has exactly one
    rejected trial per rejected draw, and the very study an uninterrupted run leaves (trial numbers included, but
    where a drawn design's trial had to be written again: `created`)."""
    storage = request.getfixturevalue("fresh_database") if backend == "postgresql" else None
    (tmp_path / "clean").mkdir()
    clean = make(tmp_path / "clean", SOBOL_RANDOM)
    clean.run()
    r = killed_then_resumed(tmp_path, monkeypatch, SOBOL_RANDOM, phase, nth, storage=storage)
    assert_rejections_once(r, SOBOL_RANDOM)
    assert len(r.counted("sobol")) == 6 and len(r.counted("rand")) == 5
    interrupted = [t for t in r.study.get_trials(deepcopy=False) if t.user_attrs.get("interrupted")]
    if phase == "created":  # the drawn design's first trial ended FAIL `interrupted`: the others, in order, as they were
        assert len(interrupted) == 1 and "draw" not in interrupted[0].user_attrs
        kept = [x[1:] for x, t in zip(story(r), r.study.get_trials(deepcopy=False)) if not t.user_attrs.get("interrupted")]
        assert kept == [x[1:] for x in story(clean)]
    else:
        assert not interrupted and story(r) == story(clean)


@pytest.mark.parametrize("phase,backend", [(p, "sqlite") for p in ("rejection", "rejection_trial", "rejection_recorded", "rejection_tell")]
                         + [("rejection_trial", "postgresql")])
def test_a_slot_taken_over_by_another_worker_mid_rejection_tells_each_draw_once(tmp_path, monkeypatch, request, phase, backend):
    """Two workers in one study (threads): the one that reaches `phase` first dies there; the other takes its slot over
    (at once: the dead one's token is gone), adopts or tells its rejected draw's trial and finishes the study."""
    import hexdesign.optimize.study as study_mod
    from tests.test_study_lifecycle import Killed

    stages = [{"name": "sobol", "kind": "sobol", "budget": 8}, {"name": "rand", "kind": "random", "budget": 6}]
    lock, arrivals = threading.Lock(), {"n": 0}

    def hook(p):
        if p == phase:
            with lock:
                arrivals["n"] += 1
                first = arrivals["n"] == 2
            if first:
                raise Killed(p)

    monkeypatch.setattr(study_mod, "pause_point", hook)
    obj = Seen(dim=3, infeasible_below=HALF)
    storage = request.getfixturevalue("fresh_database") if backend == "postgresql" else None
    runners = [make(tmp_path, stages, objective=obj, batch=2, storage=storage) for _ in range(2)]
    died = []

    def work(r):
        try:
            r.run()
        except Killed:
            died.append(r)

    threads = [threading.Thread(target=work, args=(r,)) for r in runners]
    [t.start() for t in threads]
    [t.join(300) for t in threads]
    assert len(died) == 1
    survivor = next(r for r in runners if r not in died)
    assert_rejections_once(survivor, stages)
    assert {s["name"]: len(survivor.counted(s["name"])) for s in stages} == {"sobol": 8, "rand": 6}
    assert len(obj.seen) == len({tuple(x) for x in obj.seen}) == 14 and all(x[0] >= HALF for x in obj.seen)


@pytest.mark.parametrize("stall", ["before_trial", "before_record"])
def test_a_worker_given_up_for_dead_that_goes_on_adds_no_second_rejection(tmp_path, monkeypatch, stall):
    """A worker judged dead (its lease lapsed) but alive, stalled inside a rejected draw, while another takes its slot
    over and finishes the study; then it goes on. Stalled before writing its trial (the other recorded its own first:
    this one's trial loses the record and ends FAIL `interrupted`, not `rejected`) or before recording it (the other
    adopted it): one rejected trial per draw either way."""
    from hexdesign.optimize import ledger as ledger_mod

    stages = [{"name": "sobol", "kind": "sobol", "budget": 4}]
    slow = make(tmp_path, stages)
    go, stalled = threading.Event(), threading.Event()
    peek, create = slow.ledger.peek, slow._create

    def stall_once():
        if not stalled.is_set():
            stalled.set()
            ledger_mod._LIVE_TOKENS.discard(slow.owner.token)  # judged dead: its slots are taken over at once
            assert go.wait(120)

    def stalling_peek(key):
        got = peek(key)
        if stall == "before_trial" and got is None:
            stall_once()
        return got

    def stalling_create(attrs, xi):
        tid = create(attrs, xi)
        if stall == "before_record" and "draw" in attrs:
            stall_once()
        return tid

    slow.ledger.peek, slow._create = stalling_peek, stalling_create
    t = threading.Thread(target=slow.run)
    t.start()
    assert stalled.wait(120)
    other = make(tmp_path, stages)
    other.run()  # takes the stalled worker's slot over and finishes the study
    go.set()
    t.join(120)
    assert not t.is_alive()
    assert_rejections_once(other, stages)
    assert len(other.counted("sobol")) == 4
    losers = [u for u in other.study.get_trials(deepcopy=False) if "draw" in u.user_attrs and not u.user_attrs.get("rejected")]
    assert len(losers) == (1 if stall == "before_trial" else 0)


def test_a_slot_killed_in_its_draws_until_it_is_given_up_still_tells_them(tmp_path, monkeypatch):
    """Killed MAX_INTERRUPTIONS times inside its rejected draws, the slot ends as one counted FAIL; its design is drawn
    there (milliseconds) so that its rejected draws are told once and counted, and the FAIL holds the slot's own point."""
    import hexdesign.optimize.study as study_mod
    from hexdesign.optimize.study import MAX_INTERRUPTIONS
    from tests.test_study_lifecycle import Killed, kill_at

    stages = [{"name": "sobol", "kind": "sobol", "budget": 4}]
    for _ in range(MAX_INTERRUPTIONS):  # slot 1's first draw (Sobol index 1) cannot hover: each worker dies there
        kill_at(monkeypatch, "rejection", 1)
        with pytest.raises(Killed):
            make(tmp_path, stages).run()
    monkeypatch.setattr(study_mod, "pause_point", lambda p: None)
    r = make(tmp_path, stages)
    r.run()
    assert_rejections_once(r, stages)
    counted = r.counted("sobol")
    failed = [t for t in counted if t.state == TrialState.FAIL]
    assert len(counted) == 4 and len(failed) == 1 and "interrupted 5 times" in failed[0].user_attrs["error"]
    assert failed[0].user_attrs["slot"] == 1 and [failed[0].params[n] for n in r.names] == sobol_point(3, 0, 3)
    assert r.ledger.slots("sobol")[1].design["rejected_before"] == 2  # Sobol indices 1 and 2, told (assert_rejections_once)


@pytest.mark.parametrize("killed", [False, True])
def test_a_study_from_before_stored_rejections_resumes(tmp_path, monkeypatch, killed):
    """A study whose Sobol and random rejections were only counted (the engine before they were trials), stopped midway
    (its stages' budgets reached, or a worker killed inside a slot's draws), resumes to its budgets: the slots left (and
    the one cut off) tell theirs, the finished ones stay as they were, nothing is lost, repeated or left RUNNING."""
    from tests.test_study_lifecycle import Killed, kill_at

    small = [{**s, "budget": 3} for s in SOBOL_RANDOM]
    monkeypatch.setattr(StudyRunner, "_record_rejection", lambda self, *a: None)  # as the engine before left a study
    if killed:
        kill_at(monkeypatch, "ask", 2)  # slot 1 of sobol: its rejected draws drawn, its design not stored
        with pytest.raises(Killed):
            make(tmp_path, SOBOL_RANDOM).run()
    else:
        make(tmp_path, small).run()
    old = [(t.number, t.params, t.value) for t in make(tmp_path, small).study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    assert not [t for t in make(tmp_path, small).study.get_trials(deepcopy=False) if t.user_attrs.get("rejected")]
    monkeypatch.undo()
    obj = Seen(dim=3, infeasible_below=HALF)
    r = make(tmp_path, SOBOL_RANDOM, objective=obj)
    r.run()
    trials = r.study.get_trials(deepcopy=False)
    assert all(any(t.number == n and t.params == p and t.value == v for t in trials) for n, p, v in old)  # nothing finished changed
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    assert {s["name"]: len(r.counted(s["name"])) for s in SOBOL_RANDOM} == {"sobol": 6, "rand": 5}
    designs = [tuple(sorted(t.params.items())) for s in SOBOL_RANDOM for t in r.counted(s["name"])]
    assert len(designs) == len(set(designs)) and all(x[0] >= HALF for x in obj.seen)
    told = [t for t in trials if t.user_attrs.get("rejected")]
    keys = [(t.user_attrs["stage"], t.user_attrs["slot"], t.user_attrs["draw"]) for t in told]
    assert told and len(keys) == len(set(keys))
    old_slots = {("sobol", k) for k in range(1 if killed else 3)} | ({("rand", k) for k in range(3)} if not killed else set())
    assert not {(s, k) for s, k, _ in keys} & old_slots  # the slots finished before keep their rejections counted only
    expected = {(st["name"], s.slot): s.design["rejected_before"] for st in SOBOL_RANDOM for s in r.ledger.slots(st["name"]).values()
                if (st["name"], s.slot) not in old_slots}
    assert Counter((s, k) for s, k, _ in keys) == {k: v for k, v in expected.items() if v}  # the others tell every one
    feasible = [p for p in (sobol_point(3, 0, k) for k in range(64)) if p[0] >= HALF][:6]
    assert [[t.params[n] for n in r.names] for t in r.counted("sobol")] == feasible  # the sequence an uninterrupted study evaluates

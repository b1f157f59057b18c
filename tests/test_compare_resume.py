"""The README's promise for `hexdesign-compare` ("Resuming an evaluation"), tested from outside: the app, run as a
subprocess and killed (SIGKILL to its process group) or stopped with Ctrl-C (SIGINT) at a random instant, then run
again with the same command in the same run folder, ends with the results of a run never interrupted, bitwise
(CPU), for both batchings: one batch per (variant, task), and one per design."""

from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

BATCHINGS = ("together", "per_design")
# the cheapest comparison that still passes halving boundaries: 3 designs x 2 variants (default, smooth: CAPS) on one task
# (2 batches together, 6 per design; no cross-task rows), 2 repeats of 2 seeds, 2 stages of 3 epochs; the sensitivity,
# smoothing and significance tables and the figures; a design vector that needs no collision repair (the repair's search
# takes seconds); no MLflow (tests/test_tracking.py checks that a rerun continues its runs). About 13 s a run on 2 shared cores
TINY = ["compare=smoke", "compare.tracking.enabled=false", "compare.tasks=[smoke]", "compare.variants=[default,smooth]",
        "compare.sensitivity.task=smoke", "compare.sensitivity.fields=[gate_size_m]", "compare.sensitivity.scales=[1.0,1.25]",
        "compare.repeats=2", "compare.evaluation.seeds=2", "compare.evaluation.epochs=[3,3]", "compare.evaluation.keep=[1,1]",
        "compare.evaluation.ranking_episodes=8", "compare.evaluation.final_episodes=16", "compare.measure_episodes=8",
        "compare.optimized.xi=[0.5,0.5,0.5,0.6,0.5,0.5,0.5,0.5,0.4,0.5,0.5,0.5,0.5,0.5,0.5]",
        'compare.ppo_overrides=["envs_per_seed=32","minibatch_size=128","hidden=[16,16]"]']
CHECKPOINTS = {"together": 2, "per_design": 6}  # batches: one per variant, one per variant and design
BOUNDARIES = 2  # per batch: the first stage's, the last stage's (before the final measurement)
RESULT_FILES = ("summary.json", "results.csv", "summary.csv", "significance.csv", "smoothing.csv", "designs.json")
RESUMED = "resuming the evaluation from"  # hexdesign.evaluation.halving's log line (the console shows it)


def _cmd(out: Path, batching: str) -> list[str]:
    return [sys.executable, "-m", "hexdesign.apps.compare", *TINY, f"compare.batching={batching}", f"hydra.run.dir={out}"]


def _env() -> dict:
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.path.join(root, "plugins"), os.environ.get("PYTHONPATH", "")])}


def _start(out: Path, batching: str, stderr=subprocess.DEVNULL) -> subprocess.Popen:
    """The app in a session of its own: a signal to its process group reaches whatever it started, as a terminal's would."""
    return subprocess.Popen(_cmd(out, batching), env=_env(), stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)


def _checkpoints(out: Path) -> list[Path]:
    return sorted((out / "checkpoints").glob("*.pt"))


def _signal_after(p: subprocess.Popen, seconds: float, sig: int = signal.SIGKILL, timeout=300) -> bool:
    """Send `sig` to p's process group `seconds` from now unless p ended before; True if p ended by it."""
    try:
        p.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:  # it ended just now
            pass
        p.wait(timeout=timeout)
    return p.returncode == (130 if sig == signal.SIGINT else -sig)  # the app turns Ctrl-C into exit code 130


def _wait_for_a_checkpoint(p: subprocess.Popen, out: Path, timeout=300) -> float:
    """Seconds from now until the first batch's first boundary is on disk (p still running), polled every 10 ms."""
    t0 = time.perf_counter()
    while not _checkpoints(out):
        assert p.poll() is None, f"the comparison ended (exit code {p.returncode}) before its first halving boundary"
        assert time.perf_counter() - t0 < timeout, "no halving boundary reached"
        time.sleep(0.01)
    return time.perf_counter() - t0


def _boundaries(out: Path) -> int:
    """Halving boundaries the run folder's checkpoints hold, summed over its batches; each checkpoint must load whole."""
    import torch

    done = 0
    for path in _checkpoints(out):
        state = torch.load(path, map_location="cpu", weights_only=True)  # a half-written file would fail here
        assert isinstance(state, dict) and state.get("fingerprint"), path
        done += int(state["next_stage"])
    return done


def _hidden(out: Path) -> list[str]:
    """Hidden files left in the run folder (a temporary file of an atomic write, abandoned by a kill)."""
    return sorted(str(p.relative_to(out)) for p in out.rglob(".*") if p.is_file() and ".hydra" not in p.parts)


def _finish(out: Path, batching: str, timeout=300) -> str:
    """The same command run to its end in the same folder; its console output."""
    r = subprocess.run(_cmd(out, batching), env=_env(), capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def _exact(x):
    """Every float by its bits (float.hex: NaN equals NaN, 0.0 differs from -0.0), in containers as they are."""
    if isinstance(x, float):
        return x.hex()
    if isinstance(x, dict):
        return {k: _exact(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_exact(v) for v in x]
    return x


def _performance(out: Path) -> dict:
    """results.csv: each trained policy's task performance, gates and crash rate per measurement, by their bits."""
    with open(out / "results.csv", newline="") as f:
        return {(r["design"], r["variant"], r["train_task"], r["eval_task"], r["field"], r["scale"], r["repeat"]):
                tuple(float(r[k]).hex() for k in ("task_performance", "gates_crossed", "gates_missed", "crash_rate"))
                for r in csv.DictReader(f)}


def _results(out: Path) -> dict:
    """What a comparison finds (no wall time is among them): the per-policy values, summary.json's tables by their
    bits, and every table file as written (pandas writes a float's shortest round-trip repr: text equal, bits equal)."""
    return {"performance": _performance(out), "summary.json": _exact(json.loads((out / "summary.json").read_text())),
            **{name: (out / name).read_text() for name in RESULT_FILES[1:]}}


def _files(out: Path) -> set[str]:
    """The run folder's files but the hidden ones (temporary files of atomic writes): what a reader sees."""
    return {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and not any(s.startswith(".") for s in p.relative_to(out).parts)}


@dataclass
class Straight:
    results: dict
    files: set
    seconds: float  # its wall time
    first_checkpoint_s: float  # when its first halving boundary was on disk
    last_checkpoint_s: float  # when its last one was (then the measurements, figures and files)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The uninterrupted comparison of each batching, run once for the module."""
    runs = {}

    def get(batching: str) -> Straight:
        if batching not in runs:
            base = tmp_path_factory.mktemp(f"straight_{batching}")
            out = base / "run"  # (made by the app, as in the tests' runs)
            with open(base / "stderr.txt", "w+") as err:  # (not a pipe: nobody reads it while the app runs)
                t0 = time.perf_counter()
                p = _start(out, batching, stderr=err)
                first = _wait_for_a_checkpoint(p, out)
                last, seen = first, None
                while p.poll() is None:  # each boundary renames a new file over its batch's checkpoint
                    now = {c.name: c.stat().st_ino for c in _checkpoints(out)}
                    if now != seen:
                        last, seen = time.perf_counter() - t0, now
                    time.sleep(0.01)
                    assert time.perf_counter() - t0 < 300, "the straight comparison did not end"
                seconds = time.perf_counter() - t0
                err.seek(0)
                assert p.returncode == 0, err.read()[-3000:]
            res = _results(out)
            assert len(_checkpoints(out)) == CHECKPOINTS[batching] and _boundaries(out) == BOUNDARIES * CHECKPOINTS[batching]
            assert len({v[0] for v in res["performance"].values()}) > 2  # trained policies, not zeros: the comparison is not vacuous
            runs[batching] = Straight(res, _files(out), seconds, first, last)
        return runs[batching]

    return get


def _check_resumed(out: Path, ref: Straight) -> None:
    assert _results(out) == ref.results
    assert _files(out) == ref.files  # every file of the straight run, and no other (e.g. a half-written one beside it)


@pytest.mark.timeout(1200)
@pytest.mark.slow  # in CI the Ctrl-C test below resumes a comparison (per design)
@pytest.mark.parametrize("batching", BATCHINGS)
def test_a_comparison_killed_after_a_boundary_resumes_to_the_same_results(batching, straight, tmp_path):
    """SIGKILLed at a random instant after its first halving boundary (in training, or in the measurements, the figures or
    the writing), the same command in the same folder resumes from the checkpoints and ends with the straight run's results."""
    ref = straight(batching)
    rng = random.Random()
    for attempt in range(3):  # a kill late in the run may come after the run ended: start again in a fresh folder
        out = tmp_path / f"killed{attempt}"
        p = _start(out, batching)
        _wait_for_a_checkpoint(p, out)
        # as long as the straight run went on training after its first boundary, or on to 9/10 of its end
        after_s = rng.uniform(0.0, ref.last_checkpoint_s - ref.first_checkpoint_s if rng.random() < 0.5 else
                              0.9 * (ref.seconds - ref.first_checkpoint_s))
        if _signal_after(p, after_s):
            break
    else:
        pytest.fail("three runs ended before their kill")
    print(f"{batching}: killed {after_s:.2f} s after its first boundary (straight run {ref.seconds:.1f} s, boundaries at "
          f"{ref.first_checkpoint_s:.1f} to {ref.last_checkpoint_s:.1f} s), {_boundaries(out)} of {BOUNDARIES * CHECKPOINTS[batching]} "
          "boundaries on disk")
    assert _boundaries(out) > 0
    assert RESUMED in _finish(out, batching)
    _check_resumed(out, ref)


@pytest.mark.timeout(1200)
def test_a_comparison_stopped_with_ctrl_c_says_so_and_resumes_to_the_same_results(straight, tmp_path):
    """Ctrl-C (SIGINT to the process group) at a random instant after the first boundary: exit code 130 and one line
    saying how to go on, no traceback; the same command then ends with the straight run's results."""
    ref = straight("per_design")
    rng = random.Random()
    for attempt in range(3):
        out = tmp_path / f"interrupted{attempt}"
        with open(tmp_path / f"stderr{attempt}", "w+") as err:
            p = _start(out, "per_design", stderr=err)
            _wait_for_a_checkpoint(p, out)
            after_s = rng.uniform(0.0, 0.6) * (ref.seconds - ref.first_checkpoint_s)
            stopped = _signal_after(p, after_s, signal.SIGINT)
            err.seek(0)
            text = err.read()
        if p.returncode == 0:  # it ended before the signal
            continue
        assert stopped and p.returncode == 130, text[-3000:]
        break
    else:
        pytest.fail("three runs ended before their Ctrl-C")
    print(f"per_design: Ctrl-C {after_s:.2f} s after its first boundary, {_boundaries(out)} of "
          f"{BOUNDARIES * CHECKPOINTS['per_design']} boundaries on disk")
    assert "Traceback" not in text, text[-3000:]
    said = [line for line in text.splitlines() if "interrupted" in line]
    assert said == ["interrupted: nothing finished is lost; the same command resumes the comparison, each batch of trainings from "
                    f"its last halving boundary, when run again in the same folder (hydra.run.dir={out})"], text[-3000:]
    assert not _hidden(out)  # Ctrl-C while a file was written removes its temporary file
    assert RESUMED in _finish(out, "per_design")
    _check_resumed(out, ref)


def _killed(out: Path, batching: str, after_s: float, from_a_boundary: bool = False) -> tuple[bool, int]:
    """The app started in `out` and SIGKILLed after_s later (from_a_boundary: after_s after the first new checkpoint it
    writes, so that the kill falls on its own timeline's training): (killed, the halving boundaries on disk when it died)."""
    p = _start(out, batching)
    if from_a_boundary:
        t0 = time.perf_counter()
        while not _checkpoints(out) and p.poll() is None and time.perf_counter() - t0 < 300:
            time.sleep(0.01)
    killed = _signal_after(p, after_s)
    return killed, _boundaries(out)


@pytest.mark.slow
@pytest.mark.timeout(3000)
@pytest.mark.parametrize("batching", BATCHINGS)
def test_a_comparison_killed_at_many_random_instants_resumes_to_the_same_results(batching, straight, tmp_path):
    """Six comparisons, each SIGKILLed at a random instant, then run again in the same folder, each rerun killed again with
    probability 1/2 (uniform over the straight run's wall time), then run to the end: each ends with the straight run's
    results. The first kills fall, in turns, uniformly over as long as the straight run trained after its first boundary,
    counted from the killed run's own first boundary (batches in their second stage or not yet begun), and uniformly
    over the straight run's wall time from 3/4 of its first boundary on (measurements, figures, files too); enough
    kills came after a boundary, so the reruns resumed from checkpoints."""
    ref = straight(batching)
    rng = random.Random()
    kills = resumed_from_a_checkpoint = in_training = 0
    total = BOUNDARIES * CHECKPOINTS[batching]
    for k in range(6):
        out = tmp_path / f"killed{k}"
        instants = [(rng.uniform(0.0, ref.last_checkpoint_s - ref.first_checkpoint_s), True) if k % 2 else
                    (rng.uniform(0.75 * ref.first_checkpoint_s, ref.seconds), False)]
        if rng.random() < 0.5:
            instants.append((rng.uniform(0.0, ref.seconds), False))
        for after_s, from_a_boundary in instants:
            killed, done = _killed(out, batching, after_s, from_a_boundary)
            kills += killed
            resumed_from_a_checkpoint += killed and done > 0
            in_training += killed and 0 < done < total
            print(f"{batching} #{k}: kill {after_s:.2f} s after its {'first boundary' if from_a_boundary else 'start'} (straight run "
                  f"{ref.seconds:.1f} s, boundaries at {ref.first_checkpoint_s:.1f} to {ref.last_checkpoint_s:.1f} s): "
                  f"{'killed' if killed else 'it had ended'}, {done} of {total} boundaries on disk")
        _finish(out, batching)
        _check_resumed(out, ref)
        left = _hidden(out)
        if left:
            print(f"{batching} #{k}: temporary files left by the kills: {left}")
    print(f"{batching}: {kills} kills, {resumed_from_a_checkpoint} after a boundary ({in_training} before the last one)")
    assert resumed_from_a_checkpoint >= 2, (kills, resumed_from_a_checkpoint)  # the kills exercised the resume

"""hexdesign-play: a kept policy flown on a task; its flights, figures, animation and refusals."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image

from hexdesign import provenance
from hexdesign.design.build import build_airframe
from hexdesign.evaluation.flight import fly
from hexdesign.evaluation.halving import policy_state
from hexdesign.evaluation.performance import deterministic_policy, run_episodes
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator
from hexdesign.viz.flight import animate_episode, frame_steps, mp4_available, plot_attitude, plot_motors, plot_paths
from tests.test_figures import captured, check, legend_labels  # noqa: F401  (captured: the fixture)

TASK = TaskConfig(name="smoke", gate_size_m=1.5, jump_probability=0.0, episode_s=1.5)


def _policy(seed=3, n_motors=6):
    m = ActorCritic(1, 15, n_motors, [16, 16], seed=seed)
    with torch.no_grad():
        for p in m.actor.parameters():
            p.mul_(2.0)  # actions that differ between motors and steps
    return m


@pytest.fixture
def planar(design_of, constants):
    return build_airframe(design_of("planar"), constants).airframe


def _flight(af, episodes=5, seed=4):
    sim = Simulator([af], np.zeros(episodes, int), TASK, MotorConfig(), SimConfig(), seed=seed, domain_randomization=False)
    return fly(sim, deterministic_policy(_policy(), 5.0), af.speed_min_rps, af.speed_max_rps)


def test_a_flight_scores_each_episode_as_the_evaluation_measures_it(planar):
    """The same policy and seed: the recorded episodes' crossed, missed and crashes are run_episodes' numbers."""
    f = _flight(planar)
    sim = Simulator([planar], np.zeros(5, int), TASK, MotorConfig(), SimConfig(), seed=4, domain_randomization=False)
    five = ActorCritic.from_states([policy_state(_policy(), 3)] * 5)  # 5 runs of one episode each, one policy
    ref = run_episodes(sim, 5, deterministic_policy(five, 5.0))
    assert f.crossed.tolist() == ref.gates_crossed.tolist() and f.missed.tolist() == ref.gates_missed.tolist()
    assert f.crashed.astype(float).tolist() == ref.crash_rate.tolist()
    assert f.task_performance.tolist() == ref.task_performance.tolist()
    t = f.pos.shape[1] - 1
    assert f.pos.shape == (5, t + 1, 3) and f.command.shape == (5, t, 6) and f.speed.shape == (5, t + 1, 6)
    assert ((f.steps >= 1) & (f.steps <= 150)).all() and t == f.steps.max()
    for e in range(5):  # past its end an episode holds still; before, it moves
        n = f.steps[e]
        assert (f.pos[e, n:] == f.pos[e, n]).all() and np.abs(np.diff(f.pos[e, : n + 1], axis=0)).sum() > 0
    assert (f.command >= planar.speed_min_rps - 1e-3).all() and (f.command <= planar.speed_max_rps + 1e-3).all()
    assert f.command.std() > 1.0 and np.allclose(np.linalg.norm(f.quat, axis=-1), 1.0, atol=1e-4)


def test_each_episode_says_which_rule_ended_it_and_the_summary_counts_them(planar):
    """episodes.csv's ended_by: the simulator's rule (distance, tilt, non_finite, time_limit), a crash exactly where
    it is not the time limit; summary.json's ended_by counts every rule, 0 where none ended an episode."""
    from hexdesign.sim.state import END_RULES
    from hexdesign.viz.play import ended_by_counts, episode_table

    table = episode_table(_flight(planar, episodes=8))
    assert set(table.ended_by) <= {"+".join(c) for c in [[r] for r in END_RULES] + [["distance", "tilt"]]}, set(table.ended_by)
    assert (table.crashed == (table.ended_by != "time_limit")).all() and table.crashed.any()
    counts = ended_by_counts(table)
    assert list(counts)[:4] == ["time_limit", "distance", "tilt", "non_finite"] and sum(counts.values()) == 8
    assert counts == {k: int((table.ended_by == k).sum()) for k in counts}


def test_frames_cover_the_episode_at_most_max_frames():
    assert frame_steps(500, 0.01, 20, 1.0, 200).tolist() == list(range(0, 501, 5))  # 20 fps, real time: every 5th step
    s = frame_steps(500, 0.01, 20, 1.0, 30)
    assert len(s) <= 31 and s[0] == 0 and s[-1] == 500  # a cap: faster, the last step still shown
    assert frame_steps(3, 0.01, 20, 1.0, 200).tolist() == [0, 3]  # shorter than a frame: its start and end
    assert frame_steps(3, 0.01, 20, 0.2, 200).tolist() == [0, 1, 2, 3]  # slow motion: every step


def test_play_figures_are_titled_labelled_and_have_legends(planar, constants, tmp_path, captured):  # noqa: F811
    f = _flight(planar, episodes=3)
    plot_paths(f, TASK.gate_size_m, tmp_path / "p.png")
    check(captured[-1])
    assert sum(label.startswith("episode ") for label in legend_labels(captured[-1])) == 3
    assert {"start", "end", "crash"} <= set(legend_labels(captured[-1]))
    plot_attitude(f, tmp_path / "a.png")
    check(captured[-1])
    assert [ax.get_ylabel() for ax in captured[-1].axes] == ["roll [deg]", "pitch [deg]", "yaw [deg]"]
    plot_motors(f, 1, planar.speed_max_rps, tmp_path / "m.png")
    check(captured[-1])
    assert {ax.get_title() for ax in captured[-1].axes if ax.get_visible()} == {f"motor {k}" for k in range(1, 7)}
    movie, frames, per_frame = animate_episode(f, 0, planar, constants, TASK.gate_size_m, tmp_path / "ep", max_frames=6, kind="gif")
    fig = captured[-1]
    check(fig)
    assert any(a.name == "3d" for a in fig.axes) and any("thrust" in label for label in legend_labels(fig))
    assert movie.suffix == ".gif" and per_frame > 0
    with Image.open(movie) as im:
        assert im.n_frames == frames <= 7 and frames >= 2


def test_a_long_track_is_drawn_stretched_and_says_so(planar, tmp_path, captured):  # noqa: F811
    """Equal axes over a 66 m track and a 1.5 m wide corridor drew every path and gate as one line."""
    import dataclasses

    f = _flight(planar, episodes=2)
    pos = f.pos.copy()
    pos[..., 0] *= 60.0  # the x span of a long track, y and z as flown
    plot_paths(dataclasses.replace(f, pos=pos), TASK.gate_size_m, tmp_path / "p.png", "planar on smoke, policy.pt")
    fig = captured[-1]
    top, side = fig.axes[:2]
    assert top.get_title().endswith("(axes not to scale)") and top.get_aspect() == "auto"
    assert "planar on smoke, policy.pt" in fig._suptitle.get_text()
    plot_paths(_flight(planar, episodes=2), TASK.gate_size_m, tmp_path / "q.png")
    assert "not to scale" not in captured[-1].axes[0].get_title() and captured[-1].axes[0].get_aspect() == 1.0


@pytest.mark.skipif(not mp4_available(), reason="ffmpeg is not installed (apt-get install ffmpeg): GIF only")
def test_the_animation_is_an_mp4_where_ffmpeg_is_installed(planar, constants, tmp_path):
    f = _flight(planar, episodes=1)
    movie, frames, _ = animate_episode(f, 0, planar, constants, TASK.gate_size_m, tmp_path / "ep", max_frames=4)
    assert movie.suffix == ".mp4" and movie.stat().st_size > 1000 and movie.read_bytes()[4:8] == b"ftyp"


@pytest.mark.parametrize("kind,ffmpeg_too", [("mp4", True), ("mp4", False), ("gif", False)])
def test_an_animation_cut_off_by_ctrl_c_leaves_no_movie(planar, constants, tmp_path, monkeypatch, kind, ffmpeg_too):
    """Ctrl-C in a terminal reaches ffmpeg too: its exit status 255 came out as a CalledProcessError traceback (exit 1),
    and the movie of the frames so far stayed behind as episode.mp4, which plays as if whole."""
    import signal

    from matplotlib import animation

    if kind == "mp4" and not mp4_available():
        pytest.skip("ffmpeg is not installed")
    writer = animation.FFMpegWriter if kind == "mp4" else animation.PillowWriter
    grab, grabbed = writer.grab_frame, []

    def grab_then_ctrl_c(self, **kw):
        grab(self, **kw)
        grabbed.append(1)
        if len(grabbed) == 3:
            if ffmpeg_too:
                self._proc.send_signal(signal.SIGINT)
                self._proc.wait(timeout=30)
            raise KeyboardInterrupt

    monkeypatch.setattr(writer, "grab_frame", grab_then_ctrl_c)
    f = _flight(planar, episodes=1)
    with pytest.raises(KeyboardInterrupt):
        animate_episode(f, 0, planar, constants, TASK.gate_size_m, tmp_path / "episode", max_frames=8, kind=kind)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def _play(tmp_path, *overrides, run="run", env=None, timeout=200):
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.play", "task=smoke", "task.episode_s=1.0", "episodes=2", "max_frames=4",
                           f"hydra.run.dir={tmp_path}/{run}", *overrides], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.timeout(460)  # >= its subprocess timeouts + a margin (tests/test_suite_timeouts.py)
def test_play_flies_a_policy_file_and_an_mlflow_runs_policy(tmp_path):
    torch.save(policy_state(_policy(), 3), tmp_path / "policy.pt")
    r = _play(tmp_path, f"policy={tmp_path}/policy.pt", "design=planar", "animation=gif")
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "run"
    s = json.loads((out / "summary.json").read_text())
    assert s["software"] == provenance.software()  # every app's result names its packages
    for f in ("summary.json", "episodes.csv", "paths.png", "attitude.png", "motors.png", "episode.gif"):
        assert f"  {f}" in r.stdout and (out / f).stat().st_size > 0, f  # every file listed
    assert s["episodes"] == 2 and s["animation"]["frames"] <= 5 and s["animation"]["seconds_per_frame"] > 0
    assert "task performance" in r.stdout and "episodes ended by time_limit" in r.stdout
    assert set(s["ended_by"]) >= {"time_limit", "distance", "tilt", "non_finite"} and sum(s["ended_by"].values()) == 2
    assert "ended_by" in (out / "episodes.csv").read_text().splitlines()[0]
    # the same policy as an MLflow run's artifact, by its run id: the same flights
    from hexdesign.optimize.objective import Outcome
    from hexdesign.tracking.config import TrackingConfig
    from hexdesign.tracking.mlflow_tracker import MlflowTracker

    uri = f"sqlite:///{tmp_path}/ml.db"
    rid = MlflowTracker(TrackingConfig(tracking_uri=uri, artifact_root=str(tmp_path / "art"))).log_evaluation(
        "kept", None, Outcome(1.0, artifacts={"policy": tmp_path / "policy.pt"}))
    r = _play(tmp_path, f"policy={rid}", f"tracking_uri={uri}", "design=planar", "animation=none", run="byid")
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "byid" / "episodes.csv").read_text() == (out / "episodes.csv").read_text()
    assert not list((tmp_path / "byid").glob("episode.*"))


TRAINED_ON = {"design": "franchi", "task": "smoke", "n_motors": 6, "dt_s": 0.01, "speed_min_rps": 10.0, "speed_max_rps": 300.0}


def _play_as_given(tmp_path, policy, *overrides, run="run"):
    """hexdesign-play with no design= or task= unless given here (_play names task=smoke)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(os.path.dirname(__file__)), os.environ.get("PYTHONPATH", "")]),
           "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "hexdesign.apps.play", f"policy={policy}", "task.episode_s=1.0", "episodes=2",
                           "animation=none", f"hydra.run.dir={tmp_path}/{run}", *overrides], capture_output=True, text=True,
                          timeout=300, env=env)


@pytest.mark.timeout(1260)  # >= its subprocess timeouts (4 of them) + a margin (tests/test_suite_timeouts.py)
def test_play_flies_the_design_and_task_the_policy_was_trained_on_unless_told_otherwise(tmp_path):
    """A newcomer's trial: a franchi policy flown without design= flew planar (the config's default) with a one-line
    warning, although its file says what it was trained on (trained_on). Play takes design and task from there when the
    command line does not name them, and says so; given ones win, with the warning; an encoding's point it cannot know."""
    torch.save(policy_state(_policy(), 3, 5.0, TRAINED_ON), tmp_path / "franchi.pt")
    r = _play_as_given(tmp_path, tmp_path / "franchi.pt", "task.gate_size_m=1.2")  # a task field: still the policy's task
    assert r.returncode == 0, r.stderr[-3000:]
    assert "flying design franchi (as the policy was trained) on task smoke (as the policy was trained)" in r.stdout, r.stdout[-3000:]
    assert "warning" not in r.stderr, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert (s["design"], s["task"], s["design_chosen"], s["task_chosen"]) == ("franchi", "smoke", "as the policy was trained",
                                                                              "as the policy was trained")
    flown = (tmp_path / "run" / ".hydra" / "config.yaml").read_text()  # the run's record: what was flown
    assert "name: franchi" in flown and "name: smoke" in flown and "gate_size_m: 1.2" in flown and "name: planar" not in flown
    # given on the command line: flown so, with the warning that it is not what the policy was trained for
    r = _play_as_given(tmp_path, tmp_path / "franchi.pt", "design=shen", "task=task_b", run="given")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "flying design shen (as given) on task task_b (as given)" in r.stdout
    assert "warning: the policy was trained for design 'franchi' (flown: 'shen') and task 'smoke' (flown: 'task_b')" in r.stderr
    # a point of an encoding: its file names the encoding, not the point
    torch.save(policy_state(_policy(), 3, 5.0, {**TRAINED_ON, "design": "hex15"}), tmp_path / "hex15.pt")
    r = _play_as_given(tmp_path, tmp_path / "hex15.pt", run="encoding")
    assert r.returncode == 2 and r.stderr.strip() == ("error: design: the policy was trained for a point of encoding 'hex15', which its "
                                                      "file does not record: give design=hex15 design.xi=[...] (the xi of its "
                                                      "evaluation's summary.json)"), r.stderr[-3000:]
    assert not (tmp_path / "encoding").exists()
    # a file that says nothing: the defaults, said to be guesses
    torch.save(policy_state(_policy(), 3), tmp_path / "bare.pt")
    r = _play_as_given(tmp_path, tmp_path / "bare.pt", run="bare")
    assert r.returncode == 0 and "flying design planar (the default) on task task_b (the default)" in r.stdout, r.stderr[-3000:]
    assert ("warning: the policy file does not record what it was trained on: design planar and task task_b are the defaults; "
            "give design=... task=... as it was trained") in r.stderr


@pytest.mark.timeout(1060)  # >= its subprocess timeouts (5 of them) + a margin (tests/test_suite_timeouts.py)
def test_play_refuses_a_policy_of_another_airframe_and_bad_fields_writing_nothing(tmp_path):
    torch.save(policy_state(_policy(n_motors=6), 3), tmp_path / "policy.pt")
    good = f"policy={tmp_path}/policy.pt"
    cases = [((good, "design=planar_quad"), "error: design: the policy commands 6 motors, the design has 4"),
             ((good, "animate_episode=2"), "error: animate_episode: must be below episodes (2), got 2"),
             ((good, "animation=webm"), "error: animation: must be one of"),
             ((f"policy={tmp_path}/nothing.pt",), "error: policy: no such policy file"),
             ((good, "animation=mp4"), "error: animation: mp4 needs ffmpeg")]
    (tmp_path / "rc").mkdir()  # matplotlib without ffmpeg, wherever ffmpeg is installed
    (tmp_path / "rc" / "matplotlibrc").write_text("animation.ffmpeg_path: /nonexistent/ffmpeg\n")
    no_ffmpeg = {**os.environ, "MATPLOTLIBRC": str(tmp_path / "rc")}
    for i, (overrides, message) in enumerate(cases):
        r = _play(tmp_path, *overrides, run=f"bad{i}", env=no_ffmpeg)
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, (overrides, r.stderr[-1500:])
        assert not (tmp_path / f"bad{i}").exists(), overrides


@pytest.mark.parametrize("app,says", [("play", "nothing half-written was kept; the same command starts hexdesign-play again"),
                                      ("fit_motor", "the same command starts hexdesign-fit-motor again"),
                                      ("evaluate", "the same command resumes the evaluation from its last halving boundary when run "
                                                   "again in the same folder"),
                                      ("compare", "the same command resumes the comparison, each batch of trainings from its last "
                                                  "halving boundary, when run again in the same folder"),
                                      ("optimize", "the same command resumes the study, and each design cut off in training")])
def test_ctrl_c_says_how_the_app_goes_on(capsys, app, says):
    """Every app said a study resumes, and an evaluation from its last halving boundary: play and fit-motor have neither,
    and an evaluation, a comparison and a study each resume in their own way (hexdesign.apps.common.interrupted_line)."""
    from hexdesign.apps.common import user_errors_exit

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(SystemExit) as e:
        user_errors_exit(interrupted, app)()
    line = capsys.readouterr().err.strip()
    assert e.value.code == 130 and line.startswith("interrupted: ") and says in line, line
    others = {"study": ("optimize",), "evaluation": ("evaluate",), "comparison": ("compare",)}
    assert not any(word in line for word, apps in others.items() if app not in apps), line  # only its own


@pytest.mark.parametrize("storage,objective,says", [
    ("sqlite:///{tmp}/s.db", "airframe", "resumes study 'mine' in sqlite:///{tmp}/s.db, each design cut off in training from its "
                                         "last halving boundary (kept in {tmp}/s-checkpoints/mine/, beside the storage; this "
                                         "run's folder: hydra.run.dir=None)"),
    ("postgresql://me:secret@db.example/hex", "airframe", "resumes study 'mine' in postgresql://me:***@db.example/hex, each design "
                                                          "cut off in training from its last halving boundary when run again in "
                                                          "the same folder (hydra.run.dir=None)"),
    ("sqlite:///{tmp}/s.db", "analytic", "resumes study 'mine' in sqlite:///{tmp}/s.db (this run's folder: hydra.run.dir=None)"),
])
def test_ctrl_c_of_a_study_names_it_its_storage_and_where_its_trainings_resume(capsys, tmp_path, storage, objective, says):
    """hexdesign-optimize's line names the study and its storage (no password), and where the designs cut off in training
    resume from: their checkpoints lie beside a SQLite storage (any run folder resumes), else in the run folder; a
    stand-in objective trains nothing, so no halving boundary is named."""
    from omegaconf import OmegaConf

    from hexdesign.apps.common import user_errors_exit

    def interrupted(cfg):
        raise KeyboardInterrupt

    cfg = OmegaConf.create({"optimizer": {"study_name": "mine", "storage": storage.format(tmp=tmp_path)}, "objective": {"kind": objective}})
    with pytest.raises(SystemExit) as e:
        user_errors_exit(interrupted, "optimize")(cfg)
    line = capsys.readouterr().err.strip()
    assert e.value.code == 130 and line == "interrupted: nothing finished is lost; the same command " + says.format(tmp=tmp_path), line
    assert "secret" not in line and (objective == "airframe") == ("halving" in line)

"""`--help` of every app: what it does, its groups (and only those, no schemas), main fields, an example."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tests.conftest import CONF

APPS = ["inspect", "evaluate", "optimize", "compare", "report", "fit_motor", "export", "bench", "play"]


def used_groups(app: str) -> set[str]:
    defaults = OmegaConf.load(Path(CONF) / f"{app}.yaml").get("defaults", [])
    keys = [next(iter(d)).removeprefix("override ") for d in defaults if isinstance(d, dict) or OmegaConf.is_dict(d)]
    return {k.split("@")[0].split("/")[0] for k in keys}  # hydra/job_logging: Hydra's own group


@pytest.fixture(scope="module")
def help_pages():
    """Every app's `--help`, the console scripts' own pages, started together (Hydra lists its groups for
    seconds in each; in parallel the nine take the time of about four on two cores)."""
    procs = {app: subprocess.Popen([sys.executable, "-m", f"hexdesign.apps.{app}", "--help"], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True) for app in APPS}
    pages = {app: p.communicate(timeout=300) for app, p in procs.items()}  # (stdout, stderr)
    return {app: (procs[app].returncode, *pages[app]) for app in APPS}


@pytest.mark.parametrize("app", APPS)
def test_help_explains_the_app(app, help_pages):
    returncode, page, err = help_pages[app]
    assert returncode == 0, err[-2000:]
    name = f"hexdesign-{app.replace('_', '-')}"
    assert page.startswith(f"{name}: ") and "Examples:" in page and f"  {name} " in page and "Main fields:" in page
    assert "_schema" not in page and "powered by Hydra" not in page
    listed = dict(re.findall(r"^  (\w+):\s+(.+)$", page.split("Groups it uses")[1].split("\n\n")[0], re.M)) if "Groups it uses" in page else {}
    assert set(listed) == used_groups(app) - {"hydra"}  # every group it uses, no other
    for group, options in listed.items():
        assert options.split(", ") == sorted(p.stem for p in (Path(CONF) / group).glob("*.yaml")), group


@pytest.mark.parametrize("app,overrides", [("inspect", []), pytest.param("optimize", ["experiment=smoke"], marks=pytest.mark.slow),
                                           pytest.param("bench", ["target=gain"], marks=pytest.mark.slow)])  # CI: inspect's (Hydra's page: 25 s each)
def test_the_fast_help_page_is_hydras_own_page(app, overrides):
    """`--help` is rendered by hexdesign.apps.help.fast_help (1.5 s instead of Hydra's 7.5 s); the page, with
    overrides after it too, must be the one Hydra's own `--help` renders (Hydra's main, under the app's two
    wrappers: refuse_empty_groups and the rest, then fast_help)."""
    hydras = subprocess.run([sys.executable, "-c", f"import sys; sys.argv = ['{app}', '--help', *{overrides!r}]; "
                             f"import hexdesign.apps.{app} as m; m.main.__wrapped__.__wrapped__()"], capture_output=True, text=True, timeout=240)
    ours = subprocess.run([sys.executable, "-m", f"hexdesign.apps.{app}", "--help", *overrides], capture_output=True, text=True, timeout=120)
    assert hydras.returncode == ours.returncode == 0, hydras.stderr[-1500:] + ours.stderr[-1500:]
    from hexdesign.apps.help import chosen_options

    chosen = chosen_options(overrides)  # ours adds what each chosen option is, from its YAML file's comment
    assert ours.stdout.replace(chosen, "") == hydras.stdout and ours.stdout.startswith(f"hexdesign-{app}")
    assert (app != "optimize") or "  experiment=smoke: The README's main job" in ours.stdout  # (bench's target is no group)


def test_a_help_with_an_option_that_does_not_exist_prints_the_page_and_the_line_a_run_prints():
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", "--help", "design=nosuchdesign"], capture_output=True, text=True,
                       timeout=240)
    assert r.returncode == 2 and r.stdout.startswith("hexdesign-inspect")
    assert r.stderr.startswith("error: design: no option 'nosuchdesign': the design options are franchi, ")


@pytest.mark.parametrize("app,given,says", [
    ("report", "study_dir={tmp}/none", "error: study_dir: {tmp}/none does not exist: give a hexdesign-optimize run folder"),
    ("report", "study_dir={tmp}", "error: study_dir: {tmp} is not a hexdesign-optimize run (no study summary.json there)"),
    ("report", "compare_dir={tmp}", "error: compare_dir: {tmp} is not a hexdesign-compare run (no summary.csv)"),
    ("play", "policy={tmp}/none.pt", "error: policy: no such policy file: {tmp}/none.pt"),
    ("export", "run={tmp}", "error: run: {tmp} is a folder, not a policy file (give the policy.pt in it)"),
])
def test_help_with_an_input_the_run_refuses_prints_the_page_then_the_refusal(tmp_path, app, given, says):
    """`hexdesign-report study_dir=/nonexistent --help` printed the page and exited 0, saying nothing of the folder the
    run refuses (as play's and export's policy files): the page, then the run's one line, exit code 2."""
    r = subprocess.run([sys.executable, "-m", f"hexdesign.apps.{app}", given.format(tmp=tmp_path), "--help"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and r.stdout.startswith(f"hexdesign-{app}: "), r.stderr[-2000:]
    assert r.stderr.strip() == says.format(tmp=tmp_path)


@pytest.mark.parametrize("how", [["--config-dir", "{lab}"], ["--config-dir={lab}"], ["-cd", "{lab}"], ["hydra.searchpath=[file://{lab}]"]])
def test_help_reads_the_users_config_folder_as_the_run_does(tmp_path, how):
    """`--config-dir lab evaluation=mine --help` took `lab` for an override (`Error parsing override 'lab'`), and with
    `hydra.searchpath` the page left the folder's options out; a run with the same folder worked."""
    (tmp_path / "evaluation").mkdir()
    (tmp_path / "evaluation" / "mine.yaml").write_text("# The lab's one-seed protocol. More words.\ndefaults:\n  - smoke\n  - _self_\nseeds: 1\n")
    args = [a.format(lab=tmp_path) for a in how]
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", *args, "evaluation=mine", "--help"], capture_output=True,
                       text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert re.search(r"^  evaluation: .*\bmine\b", r.stdout, re.M), r.stdout  # among the group's options
    assert "  evaluation=mine: The lab's one-seed protocol." in r.stdout
    bad = subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", "--config-dir", str(tmp_path / "none"), "--help"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip() == f"error: --config-dir: '{tmp_path / 'none'}' is not a folder"

"""docs/gpu_session.sh, the script each scarce GPU visit runs: every app command in it (and each loss variant of
its `loss` stage) composes and passes validation with the current code, so no visit is refused after its boot by
a setting renamed or a value no longer allowed. The CUDA check is the one thing left to the GPU machine."""

import re
import shlex
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "gpu_session.sh"


def app_commands() -> list[tuple[str, list[str]]]:
    """(app, overrides) of every `python3 -m hexdesign.apps.<app>` line: shell defaults ${X:-d} read as d, overrides
    built from shell variables and hydra.* run folders left out; plus one bench command per `loss` variant."""
    text = SCRIPT.read_text().replace("\\\n", " ")
    out = []
    for line in text.splitlines():
        m = re.search(r"python3 -m hexdesign\.apps\.(\w+)(.*)", line)
        if m:
            rest = re.sub(r"\$\{(\w+):-([^}]*)\}", r"\2", re.split(r"[|;]|&&", m.group(2))[0])
            out.append((m.group(1), [t for t in shlex.split(rest) if "=" in t and "$" not in t and not t.startswith("hydra.")]))
    for _, overrides in re.findall(r'"(\w+):(ppo\.[^"]+)"', text):
        out.append(("bench", ["target=train", "device=cuda", "train_runs=[4,8]", "train_reference=false", *overrides.split()]))
    return out


COMMANDS = app_commands()


def test_the_script_has_its_stages_commands():
    apps = [a for a, _ in COMMANDS]
    assert len(COMMANDS) >= 20 and {"bench", "evaluate", "optimize", "compare"} <= set(apps)
    assert any("experiment=paper_task_b" in o for _, o in COMMANDS)  # the headline study


@pytest.mark.parametrize("app,overrides", COMMANDS, ids=[f"{a}:{' '.join(o)[:60]}" for a, o in COMMANDS])
def test_every_command_composes_and_validates(app, overrides, monkeypatch):
    from hexdesign.checked_config import app_config
    from hexdesign.sim import devices

    monkeypatch.setattr(devices, "_usability_problem", lambda device: None)  # the GPU machine's own check
    app_config(app, overrides)

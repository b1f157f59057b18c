"""The README's "Your own config directories" example, run as written: its YAML file is written where its
header says, and each command shown runs the app (as a module, so this checkout's code runs)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
SECTION = README.split("### Your own config directories", 1)[1].split("\n## ", 1)[0]


def _example():
    """(relative path, text) of the section's YAML file and its `hexdesign-inspect` command lines."""
    yaml_block = re.search(r"```yaml\n(.*?)```", SECTION, flags=re.S).group(1)
    path = re.match(r"# (\S+\.yaml)", yaml_block).group(1)
    bash_block = re.search(r"```bash\n(.*?)```", SECTION, flags=re.S).group(1)
    commands = [line.split("  #")[0].strip() for line in bash_block.splitlines() if line.startswith("hexdesign-")]
    return path, yaml_block, commands


def test_the_readme_example_names_a_file_and_two_ways_to_search_it():
    path, _, commands = _example()
    assert path.startswith("my_confs/design/") and len(commands) == 2
    assert any("--config-dir" in c for c in commands) and any("hydra.searchpath=" in c for c in commands)


def test_a_user_config_directory_adds_an_option_that_extends_a_shipped_one(tmp_path):
    path, text, commands = _example()
    (tmp_path / path).parent.mkdir(parents=True)
    (tmp_path / path).write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    for i, command in enumerate(commands):
        line = command.replace("hexdesign-inspect", f"{sys.executable} -m hexdesign.apps.inspect", 1)
        r = subprocess.run(["bash", "-c", f"{line} hydra.run.dir=run{i}"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, (command, r.stderr)
        s = json.loads((tmp_path / f"run{i}" / "summary.json").read_text())
        assert s["design"] == "wide_planar", command
        assert abs(sum(v * v for v in s["motors"][0]["position_m"]) ** 0.5 - 0.22) < 1e-9, command


def test_a_users_file_with_a_shipped_options_name_is_refused_not_silently_ignored(tmp_path):
    """`my_confs/design/planar.yaml` with longer arms: Hydra read the shipped planar.yaml (first on its search path),
    so the run used the shipped arms and nothing said the user's file was never read."""
    from hexdesign.errors import ConfigError
    from hexdesign.testing import check_every_option, check_option

    (tmp_path / "my_confs" / "design").mkdir(parents=True)
    (tmp_path / "my_confs" / "design" / "planar.yaml").write_text("defaults:\n  - /schema/design/baseline@_here_\n  - _self_\n"
                                                                  "name: planar\nr_m: 0.3\nmotors: []\n")
    unused = f"{tmp_path}/my_confs/design/planar.yaml"
    says = (f"design: the option 'planar' is in pkg://hexdesign.conf and in file://{tmp_path}/my_confs: Hydra reads only the first, "
            f"so {unused} is never used; give it a name of its own (e.g. planar_mine)")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    for args in (["--config-dir", "my_confs"], [f"hydra.searchpath=[file://{tmp_path}/my_confs]"]):
        r = subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", *args, "design=planar", "hydra.run.dir=run"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and r.stderr.strip() == f"error: {says}", r.stderr
        assert not (tmp_path / "run").exists()
    other = subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", "--config-dir", "my_confs", "design=franchi",
                            "hydra.run.dir=run"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert other.returncode == 0, other.stderr  # the folder itself is fine: only choosing the shadowed option is refused
    try:
        check_option("inspect", "design", "planar", [tmp_path / "my_confs"])
    except ConfigError as e:
        assert str(e) == says
    else:
        raise AssertionError("check_option accepted a file Hydra never reads")
    assert check_every_option(tmp_path / "my_confs") == {"design=planar": f"ConfigError: {says}"}

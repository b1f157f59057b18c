import json
import os
import subprocess
import sys


def test_user_config_directories_join_the_search_path(tmp_path):
    (tmp_path / "design").mkdir()
    (tmp_path / "design" / "wide_planar.yaml").write_text(
        "defaults:\n  - planar\n  - _self_\n\nname: wide_planar\nr_m: 0.22\n")
    env = {**os.environ, "HEXDESIGN_CONFIG_PATH": str(tmp_path)}
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.inspect", "design=wide_planar", f"hydra.run.dir={tmp_path}/run"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["design"] == "wide_planar"
    assert abs(sum(v * v for v in s["motors"][0]["position_m"]) ** 0.5 - 0.22) < 1e-9

import json
import subprocess
import sys

import pytest

from hexdesign import provenance
from tests.conftest import compose_cfg


def run_inspect(tmp_path, *overrides):
    return subprocess.run(
        [sys.executable, "-m", "hexdesign.apps.inspect", f"hydra.run.dir={tmp_path}", *overrides],
        capture_output=True, text=True, timeout=300,
    )


def test_inspect_writes_summary_render_and_envelope(tmp_path):
    from hexdesign.checked_config import app_config
    from hexdesign.design.inspection import inspect_airframe

    files = inspect_airframe(app_config("inspect", ["design=franchi"]), tmp_path).files
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["software"] == provenance.software()  # every app's result names its packages
    for key in ["design", "xi", "motors", "repair", "mass_kg", "com_m", "inertia_kgm2", "hover_feasible",
                "thrust_to_weight", "accel_envelope_mps2"]:
        assert key in s
    assert s["design"] == "franchi" and s["xi"] is None and len(s["motors"]) == 6
    assert set(s["accel_envelope_mps2"]) == {"+x", "-x", "+y", "-y", "+z", "-z"}
    assert s["repair"]["max_penetration_m"] <= 1e-6
    assert (tmp_path / "render.png").stat().st_size > 10_000 and (tmp_path / "envelope.png").stat().st_size > 10_000
    assert sorted(p.name for p in files) == ["envelope.png", "render.png", "summary.json"]


@pytest.mark.parametrize(
    "override,needle",
    [
        ("design=nosuch", "design"),
        ("design=hex15", "design.xi"),
        ("design.xi=[0.5,0.5]", "design.xi"),
        (f"design=hex15 design.xi=[{','.join(['0.5'] * 14)},2.0]", "design.xi"),
        ("design.r_m=abc", "design.r_m"),
    ],
)
def test_bad_input_fails_with_a_line_naming_the_field(tmp_path, override, needle):
    r = run_inspect(tmp_path / "o", *override.split())
    assert r.returncode != 0
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_configs_compose_with_the_compose_api():
    cfg = compose_cfg("inspect", ["design=quad10", "airframe.k_f=3e-5"])
    assert cfg.design.name == "quad10" and cfg.airframe.k_f == 3e-5

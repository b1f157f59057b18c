import json

import numpy as np
import pytest

from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.simulator import Simulator
from tests.conftest import compose_obj

CAD = {"mass_kg": 0.47, "com_m": [0.001, 0.0, -0.004], "inertia_kgm2": [[2.1e-3, 1e-5, 0], [1e-5, 2.3e-3, 0], [0, 0, 4.0e-3]]}


@pytest.mark.parametrize("how", ["fields", "file"])
def test_cad_overrides_reach_the_simulator(tmp_path, how):
    """A tilted baseline (rajappa) whose propellers do not overlap: the overrides are applied after the collision
    repair and do not depend on it, whose search takes seconds per build (franchi: 7-30 s; tests/test_design_repair.py
    tests it)."""
    if how == "file":
        (tmp_path / "cad.json").write_text(json.dumps(CAD))
        ov = [f"airframe.mass_override.file={tmp_path / 'cad.json'}"]
    else:
        ov = [f"airframe.mass_override.mass_kg={CAD['mass_kg']}", f"airframe.mass_override.com_m={CAD['com_m']}",
              f"airframe.mass_override.inertia_kgm2={CAD['inertia_kgm2']}"]
    cfg = compose_obj("evaluate", ["design=rajappa", *ov])
    af = build_airframe(cfg.design, cfg.airframe).airframe
    sim = Simulator([af], np.zeros(2, dtype=np.int64), TaskConfig(), MotorConfig(), SimConfig())
    np.testing.assert_allclose(sim.params["mass"].numpy(), [0.47], rtol=1e-6)
    np.testing.assert_allclose(sim.params["inertia"][0].numpy(), CAD["inertia_kgm2"], rtol=1e-6)
    # motor arms are measured from the overridden centre of mass
    np.testing.assert_allclose(sim.params["motor_pos"][0].numpy(), af.layout.positions - np.array(CAD["com_m"]), atol=1e-7)


def test_bad_cad_values_name_the_field(tmp_path):
    cfg = compose_obj("evaluate", ["design=planar", "airframe.mass_override.inertia_kgm2=[[1,0,0],[0,-1,0],[0,0,1]]"])
    with pytest.raises(ConfigError, match="inertia_kgm2"):
        build_airframe(cfg.design, cfg.airframe)
    cfg = compose_obj("evaluate", ["design=planar", f"airframe.mass_override.file={tmp_path}/none.yaml"])
    with pytest.raises(ConfigError, match="mass_override.file"):
        build_airframe(cfg.design, cfg.airframe)

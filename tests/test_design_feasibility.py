import numpy as np
import pytest

from hexdesign.design.airframe import Airframe
from hexdesign.design.build import build_airframe
from hexdesign.design.feasibility import allocation_rank, axis_envelope, hover_thrusts, is_hover_feasible

# DESIGN.md §7: point masses only, r = 0.14 m, m = 0.42 kg, thrust 0.159-3.69 N, c_q = 0.01 m.
REFERENCE = {  # +x, +y (= -y), +z in m/s^2, allocation rank
    "planar": (0.0, 0.0, 42.9, 4),
    "franchi": (6.1, 3.7, 29.4, 6),
    "rajappa": (0.9, 1.1, 39.6, 6),
    "shen": (0.3, 0.04, 27.5, 6),
}


def point_mass_airframe(layout):
    return Airframe("ref", layout, 0.42, np.zeros(3), np.eye(3) * 1e-3, 2.308e-5, 0.01, 83.0, 400.0)


@pytest.mark.parametrize("name", REFERENCE)
def test_envelope_matches_the_design_notes(design_of, name):
    af = point_mass_airframe(design_of(name).layout())
    env = axis_envelope(af)
    ax, ay, az, rank = REFERENCE[name]
    assert env["+x"] == pytest.approx(ax, abs=0.06)
    assert env["+y"] == pytest.approx(ay, abs=0.06) and env["-y"] == pytest.approx(ay, abs=0.06)
    assert env["+z"] == pytest.approx(az, abs=0.06)
    assert allocation_rank(af) == rank


def test_planar_hovers_without_lateral_authority(design_of, constants):
    af = build_airframe(design_of("planar"), constants).airframe
    t = hover_thrusts(af)
    assert t is not None
    np.testing.assert_allclose(af.allocation() @ t, [0, 0, af.mass * 9.81, 0, 0, 0], atol=1e-9)
    env = axis_envelope(af)
    assert max(env["+x"], env["-x"], env["+y"], env["-y"]) < 1e-6


def test_franchi_hovers_with_lateral_authority(design_of, constants):
    af = build_airframe(design_of("franchi"), constants).airframe
    assert is_hover_feasible(af)
    assert axis_envelope(af)["+y"] > 1.0


def test_all_motors_sideways_cannot_hover(design_of):
    d = design_of("planar")
    for m in d.motors:
        m.alpha_deg, m.gamma_deg = 90.0, m.phi_deg + 90.0  # thrust radially outward, in the xy-plane
    af = point_mass_airframe(d.layout())
    assert not is_hover_feasible(af)
    assert axis_envelope(af)["+z"] == 0.0


def test_a_design_that_cannot_hover_has_an_empty_envelope(design_of, constants):
    from hexdesign.design.feasibility import planar_envelope

    xi = [0.5, 0.5, 0.5, 0.5, 0.5, 0.2, 0.5, 0.5, 0.6, 0.1, 0.7, 0.3, 0.5, 0.4, 0.9]  # hovers only while accelerating
    af = build_airframe(design_of("hex15", f"design.xi={xi}"), constants).airframe
    assert not is_hover_feasible(af)
    from hexdesign.design.feasibility import max_acceleration

    assert max_acceleration(af, (1, 0, 0)) > 0.5  # the raw LP finds forward accelerations without a = 0
    assert all(v == 0.0 for v in axis_envelope(af).values())
    assert not planar_envelope(af, "x-y", 8).any()

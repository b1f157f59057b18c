import fcl
import numpy as np
import pytest

from hexdesign.design.poses import MotorLayout
from hexdesign.design.repair import CollisionScene, frame_with_z, penetration, repair

R = 0.0375 + 0.001  # airflow cylinder radius
L = 4 * 0.0375  # airflow cylinder length


def obj(geom, pos, axis=None):
    rot = np.eye(3) if axis is None else frame_with_z(np.asarray(axis, float))
    return fcl.CollisionObject(geom, fcl.Transform(rot, np.asarray(pos, float)))


@pytest.mark.parametrize("delta", [0.002, 0.01, 0.03])
def test_fcl_penetration_agrees_with_analytic_values(delta):
    cyl = fcl.Cylinder(R, L)
    box = fcl.Box(0.09, 0.06, 0.09)
    # parallel, side by side: overlap of the radii
    assert penetration(obj(cyl, [0, 0, 0]), obj(cyl, [2 * R - delta, 0, 0])) == pytest.approx(delta, abs=1e-6)
    # parallel, stacked along the axis
    assert penetration(obj(cyl, [0, 0, 0]), obj(cyl, [0, 0, L - delta])) == pytest.approx(delta, abs=1e-6)
    # crossed at right angles: flat end against the other's side
    assert penetration(obj(cyl, [0, 0, 0]), obj(cyl, [0, 0, L / 2 + R - delta], axis=(1, 0, 0))) == pytest.approx(delta, abs=1e-6)
    # box against a cylinder's side (x face) and against its flat end (z face)
    assert penetration(obj(box, [0, 0, 0]), obj(cyl, [0.045 + R - delta, 0, 0])) == pytest.approx(delta, abs=1e-5)
    assert penetration(obj(box, [0, 0, 0]), obj(cyl, [0, 0, 0.045 + L / 2 - delta])) == pytest.approx(delta, abs=1e-6)
    assert penetration(obj(cyl, [0, 0, 0]), obj(cyl, [2 * R + delta, 0, 0])) == 0.0


def hex_layout(positions_half, axes_half=None):
    """A mirrored 6-motor layout from motors 1..3 (vertical unless axes are given)."""
    p = np.asarray(positions_half, float)
    a = np.tile([0.0, 0.0, 1.0], (3, 1)) if axes_half is None else np.asarray(axes_half, float)
    m = np.array([1.0, -1.0, 1.0])
    return MotorLayout(np.vstack([p, (p * m)[::-1]]), np.vstack([a, (a * m)[::-1]]), np.array([1.0, -1, 1, -1, 1, -1]))


def assert_symmetric(layout):
    np.testing.assert_allclose(layout.mirror().positions, layout.positions, atol=1e-12)


def test_feasible_design_is_unchanged(design_of, constants):
    lay = design_of("planar", "design.r_m=0.2").layout()
    res = repair(lay, constants)
    assert not res.changed
    np.testing.assert_array_equal(res.layout.positions, lay.positions)
    assert np.all(res.translations == 0)


@pytest.mark.parametrize("delta", [0.005, 0.02])
def test_two_overlapping_propellers_separate_with_minimal_translation(constants, delta):
    lay = hex_layout([[0.25, 0.2, 0.0], [0.25 - (2 * R - delta), 0.2, 0.0], [-0.25, 0.25, 0.0]])
    res = repair(lay, constants, seed=0)
    assert res.changed and res.max_penetration <= 1e-6
    total = np.linalg.norm(res.translations, axis=1).sum()
    # analytic minimum: each side's pair must separate by delta, mirrored: 2 * delta over 6 motors
    assert 2 * delta - 1e-6 <= total <= 2 * delta * 1.15 + 5e-4
    assert_symmetric(res.layout)
    np.testing.assert_allclose(res.layout.axes, lay.axes)  # orientations untouched
    assert CollisionScene(res.layout, constants).total(np.zeros((6, 3))) <= 6e-6


def test_design_crossing_the_cage_is_pushed_out(constants):
    lay = hex_layout([[0.06, 0.02, 0.0], [0.0, 0.25, 0.0], [-0.25, 0.2, 0.0]])
    res = repair(lay, constants, seed=1)
    assert res.changed and res.max_penetration <= 1e-6
    assert_symmetric(res.layout)
    # analytic clearance of a vertical cylinder from the box: its axis is R from the xy-rectangle, or it is above/below
    p = res.layout.positions[0]
    gap_xy = np.linalg.norm(p[:2] - np.clip(p[:2], [-0.045, -0.03], [0.045, 0.03]))
    assert gap_xy >= R - 1e-5 or abs(p[2]) >= 0.045 + L / 2 - 1e-5


def test_random_designs_end_collision_free_symmetric_and_deterministic(design_of, constants, rng):
    enc = design_of("hex15")
    for _ in range(3):
        lay = enc.layout(rng.random(15))
        a, b = repair(lay, constants, seed=7), repair(lay, constants, seed=7)
        assert a.max_penetration <= 1e-6
        assert_symmetric(a.layout)
        np.testing.assert_array_equal(a.translations, b.translations)

import numpy as np

from hexdesign.design.mass import closest_point_on_box_surface, mass_properties


def brute_force(layout, c, n_box=24, n_rod=4000):
    """Point-cloud integration of the same bodies, independent of the closed forms."""
    size = np.asarray(c.cage_size_m)
    g = [(np.arange(n_box) + 0.5) / n_box - 0.5 for _ in range(3)]
    box = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3) * size
    pts = [box]
    w = [np.full(len(box), c.cage_mass_kg / len(box))]
    t = (np.arange(n_rod) + 0.5) / n_rod
    for p in layout.positions:
        a = closest_point_on_box_surface(p, 0.5 * size)
        pts.append(a + t[:, None] * (p - a))
        w.append(np.full(n_rod, c.arm_density_kg_per_m * np.linalg.norm(p - a) / n_rod))
    pts.append(layout.positions)
    w.append(np.full(layout.n_motors, c.motor_mass_kg))
    x, m = np.vstack(pts), np.concatenate(w)
    com = (m[:, None] * x).sum(0) / m.sum()
    r = x - com
    inertia = np.einsum("i,ij,ik->jk", m, r, r)
    inertia = np.trace(inertia) * np.eye(3) - inertia
    return m.sum(), com, inertia


def test_planar_with_14cm_arms_weighs_about_042kg(design_of, constants):
    props = mass_properties(design_of("planar").layout(), constants)
    assert abs(props.mass - 0.42) < 0.01


def test_inertia_matches_point_cloud_integration(design_of, constants, rng):
    enc = design_of("hex15")
    for _ in range(3):
        lay = enc.layout(rng.random(15))
        props = mass_properties(lay, constants)
        m, com, inertia = brute_force(lay, constants)
        assert np.isclose(props.mass, m, rtol=1e-12)
        np.testing.assert_allclose(props.com, com, atol=1e-9)
        np.testing.assert_allclose(props.inertia, inertia, rtol=2e-3, atol=1e-7)
        np.testing.assert_allclose(props.inertia, props.inertia.T)
        assert np.all(np.linalg.eigvalsh(props.inertia) > 0)


def test_off_centre_design_moves_the_centre_of_mass(design_of, constants):
    xi = np.full(15, 0.5)
    xi[1::5] = 1.0  # every motor at the top of its elevation range
    props = mass_properties(design_of("hex15").layout(xi), constants)
    assert props.com[2] > 0.01 and abs(props.com[1]) < 1e-12


def test_arms_attach_at_the_closest_cage_surface_point():
    half = np.array([0.045, 0.03, 0.045])
    np.testing.assert_allclose(closest_point_on_box_surface(np.array([0.2, 0.01, -0.1]), half), [0.045, 0.01, -0.045])
    np.testing.assert_allclose(closest_point_on_box_surface(np.array([0.0, 0.02, 0.0]), half), [0.0, 0.03, 0.0])

import numpy as np
import pytest

from hexdesign.design.poses import MotorAngles, thrust_axis
from hexdesign.errors import ConfigError

BASELINES = ["planar", "franchi", "shen", "rajappa", "planar_quad"]


def assert_mirror_symmetric(layout):
    m = layout.mirror()
    np.testing.assert_allclose(m.positions, layout.positions, atol=1e-12)
    np.testing.assert_allclose(m.axes, layout.axes, atol=1e-12)
    np.testing.assert_array_equal(m.spins, layout.spins)


@pytest.mark.parametrize("name", BASELINES)
def test_baselines_map_onto_themselves_under_the_xz_mirror(design_of, name):
    assert_mirror_symmetric(design_of(name).layout())


def test_mirror_check_can_fail(design_of):
    d = design_of("franchi")
    d.motors[0].gamma_deg += 10
    with pytest.raises(AssertionError):
        assert_mirror_symmetric(d.layout())


@pytest.mark.parametrize("name,dim,n", [("hex15", 15, 6), ("quad10", 10, 4)])
def test_encoded_designs_are_mirror_symmetric_and_invertible(design_of, rng, name, dim, n):
    enc = design_of(name)
    assert enc.dim == dim and enc.n_motors == n
    for _ in range(20):
        xi = rng.random(dim)
        lay = enc.layout(xi)
        assert lay.n_motors == n
        assert_mirror_symmetric(lay)
        np.testing.assert_allclose(np.linalg.norm(lay.axes, axis=1), 1.0)
        np.testing.assert_allclose(enc.encode_angles(enc.decode_angles(xi)), xi, atol=1e-12)


def test_decoding_the_encoding_of_a_pose_gives_the_pose_back(design_of):
    enc = design_of("hex15")
    d = np.pi / 180
    poses = [MotorAngles(0.2, 10 * d, 20 * d, -30 * d, 350 * d), MotorAngles(0.15, -5 * d, 95 * d, 45 * d, 10 * d),
             MotorAngles(0.13, 60 * d, 170 * d, 0.0, 180 * d)]
    back = enc.decode_angles(enc.encode_angles(poses))
    for a, b in zip(poses, back):
        np.testing.assert_allclose([a.r, a.theta, a.phi, a.alpha, a.gamma], [b.r, b.theta, b.phi, b.alpha, b.gamma], atol=1e-12)


def test_spins_alternate_and_axis_convention():
    np.testing.assert_allclose(thrust_axis(0.0, 1.234), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(thrust_axis(np.pi / 2, 0.0), [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(thrust_axis(np.pi / 2, np.pi / 2), [1, 0, 0], atol=1e-15)


def test_hex_spins_alternate(design_of, rng):
    np.testing.assert_array_equal(design_of("hex15").layout(rng.random(15)).spins, [1, -1, 1, -1, 1, -1])


@pytest.mark.parametrize(
    "xi,match",
    [(None, "design.xi"), ([0.5] * 14, "expected 15 values"), ([0.5] * 14 + [1.5], r"xi\[14\] = 1.5"), ([0.5] * 14 + [float("nan")], "outside")],
)
def test_bad_xi_is_rejected_naming_the_field(design_of, xi, match):
    with pytest.raises(ConfigError, match=match):
        design_of("hex15").layout(xi) if xi is not None else design_of("hex15").layout()


def test_layout_angles_come_back_in_the_canonical_range_and_rebuild_the_layout(rng):
    from hexdesign.design.poses import MotorAngles, MotorLayout

    motors = [MotorAngles(rng.uniform(0.1, 0.3), rng.uniform(-1.2, 1.2), rng.uniform(-7, 7), rng.uniform(-1.5, 1.5), rng.uniform(-7, 7))
              for _ in range(200)]
    layout = MotorLayout.from_angles(motors)
    back = layout.to_angles()
    again = MotorLayout.from_angles(back)
    np.testing.assert_allclose(again.positions, layout.positions, atol=1e-12)
    np.testing.assert_allclose(again.axes, layout.axes, atol=1e-12)
    for m, b in zip(motors, back):
        assert np.isclose(b.r, m.r) and -np.pi / 2 <= b.theta <= np.pi / 2
        assert 0 <= b.phi < 2 * np.pi and 0 <= b.alpha <= np.pi and 0 <= b.gamma < 2 * np.pi
    # a vertical axis has no gamma: 0, and gamma = 360 deg is shown as 0
    assert MotorLayout.from_angles([MotorAngles(0.2, 0.0, 0.0, 0.0, 1.0)]).to_angles()[0].gamma == 0.0
    assert MotorLayout.from_angles([MotorAngles(0.2, 0.0, 0.0, 0.5, 2 * np.pi)]).to_angles()[0].gamma == 0.0


# A plugin encoding that checks none of its fields (no validate()): the framework's layout check is all that stands
# between a sign typo and a silently different drone.
from dataclasses import dataclass  # noqa: E402
from typing import List, Optional  # noqa: E402

from hexdesign.design.airframe import AirframeConstants  # noqa: E402
from hexdesign.design.build import build_airframe, check_design  # noqa: E402
from hexdesign.design.encoding import DesignEncoding  # noqa: E402
from hexdesign.design.poses import MotorLayout, check_layout  # noqa: E402


@dataclass
class RingWithoutValidate(DesignEncoding):
    name: str = "ring"
    r_m: float = 0.16
    xi: Optional[List[float]] = None

    @property
    def dim(self) -> int:
        return 4

    def layout(self, xi=None):
        x = self.validate_xi(self.xi if xi is None else xi)
        return MotorLayout.from_angles([MotorAngles(self.r_m, 0.0, np.pi * (k + 0.5) / 2, 0.3 * (v - 0.5), 0.0)
                                        for k, v in enumerate(x)])


@dataclass
class BrokenPlugin(DesignEncoding):
    """An encoding whose decoding is buggy in one of several ways (`mode`)."""

    name: str = "broken"
    mode: str = "raise"
    xi: Optional[List[float]] = None

    @property
    def dim(self) -> int:
        return 0 if self.mode == "dim0" else 2

    def layout(self, xi=None):
        if self.mode == "raise":
            raise ValueError("plugin bug")
        if self.mode == "raise_above" and (self.xi if xi is None else xi)[0] > 0.9:
            raise KeyError("only some designs")
        if self.mode == "none":
            return None
        if self.mode == "ragged":
            return MotorLayout([[0.1, 0, 0], [0.1, 0]], np.zeros((2, 3)), np.ones(2))
        return RingWithoutValidate().layout([0.5] * 4)


@pytest.mark.parametrize("mode,message", [
    ("raise", r"^design: 'broken': its layout\(\) failed at xi = \[0.5, 0.5\]: ValueError: plugin bug$"),
    ("none", r"^design: 'broken': its layout\(\) returned NoneType, not a MotorLayout$"),
    ("ragged", r"^design: 'broken': positions, axes and spins must be arrays of numbers"),
    ("dim0", r"^design: 'broken' has no design variables \(dim = 0\)"),
])
def test_a_plugin_whose_decoding_is_buggy_is_one_config_error_naming_it(mode, message):
    with pytest.raises(ConfigError, match=message):
        check_design(BrokenPlugin(mode=mode), AirframeConstants(), needs_xi=False)


def test_a_plugin_failing_only_for_some_designs_passes_the_check_and_that_evaluation_says_which():
    """Decoded at the middle of the space it works; the design that breaks it fails as one evaluation, naming its xi
    (a study records a failed trial and goes on)."""
    enc = BrokenPlugin(mode="raise_above")
    check_design(enc, AirframeConstants(), needs_xi=False)
    with pytest.raises(ConfigError, match=r"failed at xi = \[0.95, 0.5\]: KeyError"):
        build_airframe(enc.with_xi([0.95, 0.5]), AirframeConstants())


@pytest.mark.parametrize("r_m", [-0.16, 0.0, float("nan")])
@pytest.mark.parametrize("xi", [None, [0.5] * 4])
def test_a_plugin_encodings_bad_radius_is_refused_before_any_work_with_the_motor_named(r_m, xi):
    enc = RingWithoutValidate(r_m=r_m, xi=xi)
    with pytest.raises(ConfigError, match=r"^design: 'ring': motor 1 at r = .* m: a motor's distance from the centre must be positive"):
        check_design(enc, AirframeConstants(), needs_xi=False)
    if xi is not None:
        with pytest.raises(ConfigError, match="motor 1"):
            build_airframe(enc, AirframeConstants())


def test_a_good_plugin_encoding_passes_the_check_and_builds():
    enc = RingWithoutValidate(xi=[0.2, 0.4, 0.6, 0.8])
    check_design(enc, AirframeConstants(), needs_xi=False)
    assert build_airframe(enc, AirframeConstants()).airframe.layout.n_motors == 4


def _ring(**change):
    good = RingWithoutValidate().layout([0.5] * 4)
    parts = {"positions": good.positions.copy(), "axes": good.axes.copy(), "spins": good.spins.copy(), **change}
    return MotorLayout(**parts)


@pytest.mark.parametrize("change,message", [
    ({"positions": np.zeros((3, 3))}, r"positions \(3, 3\), axes \(4, 3\) and spins \(4,\)"),
    ({"spins": np.array([])}, r"n >= 1 motors"),
    ({"positions": np.array([[np.nan, 0, 0]] + [[0.1, 0.1, 0]] * 3)}, r"motor 1 has a non-finite position"),
    ({"axes": np.array([[0, 0, 1.0]] * 3 + [[0, 0, np.inf]])}, r"motor 4 has a non-finite position .* or axis"),
    ({"positions": np.array([[0.1, 0, 0]] * 2 + [[0, 0, 0]] + [[0, 0.1, 0]])}, r"motor 3 sits at the centre"),
    ({"axes": np.array([[0, 0, 1.0]] + [[0, 0, 2.0]] * 3)}, r"motor 2 has a thrust axis of length 2, not a unit vector"),
    ({"spins": np.array([1.0, -1.0, 0.0, 1.0])}, r"motor 3 has spin 0"),
])
def test_the_layout_check_refuses_each_impossible_layout_naming_the_design_and_motor(change, message):
    with pytest.raises(ConfigError, match=r"^design: 'ring'.*" + message if "motor" in message else message):
        check_layout(_ring(**change), "ring")
    check_layout(_ring(), "ring")  # the unchanged ring passes


def test_every_built_in_design_passes_the_layout_check(design_of):
    for name in BASELINES + ["hex15", "quad10"]:
        d = design_of(name)
        check_layout(d.layout() if not hasattr(d, "dim") else d.layout(np.full(d.dim, 0.5)), name)

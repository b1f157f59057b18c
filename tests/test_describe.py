"""A design's thrust directions in words (hexdesign.design.describe): the baselines as their papers describe
them, and constructed layouts whose sentence is known, the paper's task-B shape (four up, two forward) included."""

import numpy as np
import pytest

from hexdesign.design.build import design_layout
from hexdesign.design.describe import arm_relation, describe_layout, sector
from hexdesign.design.poses import MotorLayout


def hexagon(axes) -> MotorLayout:
    phi = np.radians(np.arange(6) * 60.0)
    pos = 0.2 * np.stack([np.cos(phi), np.sin(phi), np.zeros(6)], 1)
    return MotorLayout(pos, np.asarray(axes, float), np.array([1, -1] * 3, float))


def tilted(heading_deg: float, tilt_deg: float) -> list[float]:
    h, t = np.radians(heading_deg), np.radians(tilt_deg)
    return [np.sin(t) * np.cos(h), np.sin(t) * np.sin(h), np.cos(t)]


def test_the_papers_task_b_shape_four_up_and_two_forward():
    axes = [tilted(0, 0)] * 6
    axes[1], axes[4] = tilted(3, 38), tilted(-4, 41)
    assert describe_layout(hexagon(axes)) == ("4 of 6 motors point up (within 15°); motors 2 and 5 tilt their thrust forward by 38-41°.")


def test_one_tilted_motor_is_named_by_its_direction_and_a_motor_upside_down_thrusts_down():
    axes = [tilted(0, 5)] * 6
    axes[2] = tilted(90, 30)
    axes[3] = [0.0, 0.0, -1.0]
    assert describe_layout(hexagon(axes)) == ("4 of 6 motors point up (within 15°); motor 4 tilts its thrust down; "
                                              "motor 3 tilts its thrust left by 30°.")


def test_single_tilts_in_different_directions_are_told_by_how_they_sit_to_their_arms():
    phi = np.arange(6) * 60.0
    axes = [tilted(p + (90 if k % 2 else -90), 30) for k, p in enumerate(phi)]  # alternately tangential, like franchi
    s = describe_layout(hexagon(axes))
    assert s == ("no motor points up (within 15°); motors 1, 3 and 5 tilt their thrust clockwise about the centre by 30°; "
                 "motors 2, 4 and 6 tilt their thrust counter-clockwise about the centre by 30°.")
    outward = describe_layout(hexagon([tilted(p, 20) for p in phi]))
    assert outward.endswith("motors 1, 2, 3, 4, 5 and 6 tilt their thrust outward along the arm by 20°.")


@pytest.mark.parametrize("angle,name", [(0, "forward"), (22.4, "forward"), (22.6, "forward-left"), (90, "left"), (180, "backward"),
                                        (-90, "right"), (-44, "forward-right"), (337.6, "forward"), (719, "forward")])
def test_sectors(angle, name):
    assert sector(angle) == name


@pytest.mark.parametrize("thrust,arm,relation", [(10, 0, "outward"), (190, 0, "inward"), (90, 0, "counter-clockwise"), (-90, 0, "clockwise"),
                                                 (250, 300, "clockwise"), (350, 300, "counter-clockwise"),
                                                 (30, 300, "counter-clockwise"), (125, 300, "inward")])
def test_arm_relations(thrust, arm, relation):
    assert arm_relation(thrust, arm) == relation


def test_the_baselines(design_of, constants):
    assert describe_layout(design_layout(design_of("planar"), constants)) == "all 6 motors point up (within 15° of vertical)."
    franchi = describe_layout(design_layout(design_of("franchi"), constants))
    assert "no motor points up" in franchi and "clockwise about the centre by 42°" in franchi and "counter-clockwise" in franchi

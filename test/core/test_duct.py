"""Duct walls, ultrasonic ranges (REP 117 semantics) and footprint contact."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.duct import (
    UltrasonicSensor,
    default_sensors,
    footprint_contact,
    polyline_duct,
    ranges,
    straight_duct,
)

P = PlatformParams()
DUCT = straight_duct(width_m=0.8)
SENSORS = default_sensors(P)


def test_side_ranges_in_straight_duct_by_hand():
    out = ranges(DUCT, [1.0, 0.1, 0.0], SENSORS)
    assert_allclose(out, [0.4 - 0.1 - P.t_m, 0.4 + 0.1 - P.t_m], atol=1e-12)


def test_tilted_narrow_beam_reads_slant_distance():
    sensor = UltrasonicSensor("left", 0.0, 0.0, math.pi / 2, fov_rad=0.0, n_rays=1)
    out = ranges(DUCT, [2.0, 0.0, 0.3], [sensor])
    assert out[0] == pytest.approx(0.4 / math.cos(0.3))


def test_cone_reads_nearest_echo():
    sensor = UltrasonicSensor("left", 0.0, 0.0, math.pi / 2, fov_rad=math.radians(30), n_rays=7)
    assert ranges(DUCT, [2.0, 0.0, 0.2], [sensor])[0] == pytest.approx(0.4, rel=1e-3)


def test_out_of_range_is_plus_inf_and_too_close_minus_inf():
    far = UltrasonicSensor("l", 0.0, 0.0, math.pi / 2, max_range_m=0.3)
    near = UltrasonicSensor("l", 0.0, 0.0, math.pi / 2, min_range_m=0.5)
    assert ranges(DUCT, [1.0, 0.0, 0.0], [far])[0] == math.inf
    assert ranges(DUCT, [1.0, 0.0, 0.0], [near])[0] == -math.inf
    # the 15 deg cone meets the side walls 0.4 / tan(7.5 deg) = 3.04 m ahead: beyond 2 m
    forward = UltrasonicSensor("f", 0.0, 0.0, 0.0, max_range_m=2.0)
    assert ranges(DUCT, [1.0, 0.0, 0.0], [forward])[0] == math.inf


def test_noise_dropout_and_seeding():
    sensor = UltrasonicSensor("l", 0.0, 0.0, math.pi / 2, noise_std_m=0.01)
    pose = np.broadcast_to([1.0, 0.0, 0.0], (4000, 3))
    a = ranges(DUCT, pose, [sensor], np.random.default_rng(5))
    b = ranges(DUCT, pose, [sensor], np.random.default_rng(5))
    assert_allclose(a, b)
    assert np.mean(a) == pytest.approx(0.4, abs=1e-3)
    assert np.std(a) == pytest.approx(0.01, rel=0.1)
    lost = UltrasonicSensor("l", 0.0, 0.0, math.pi / 2, dropout_prob=1.0)
    assert np.all(ranges(DUCT, pose[:10], [lost], np.random.default_rng(1)) == math.inf)


def test_batched_poses_shape():
    poses = np.zeros((3, 2, 3))
    poses[..., 0] = 1.0
    assert ranges(DUCT, poses, SENSORS).shape == (3, 2, 2)


def test_bent_duct_wall_ahead():
    bent = polyline_duct([(0.0, 0.0), (5.0, 0.0), (5.0, 5.0)], 0.8)
    forward = UltrasonicSensor("f", 0.0, 0.0, 0.0, fov_rad=0.0, n_rays=1)
    assert ranges(bent, [3.0, 0.0, 0.0], [forward])[0] == pytest.approx(5.4 - 3.0)


def test_footprint_contact():
    poses = np.array([[1.0, 0.0, 0.0],  # centred
                      [1.0, 0.3, 0.0],  # left side past the wall (0.3 + t > 0.4)
                      [1.0, 0.0, math.pi / 2]])  # across a narrow duct below
    assert list(footprint_contact(DUCT, poses, P)) == [False, True, False]
    narrow = straight_duct(width_m=0.28)
    assert footprint_contact(narrow, [1.0, 0.0, math.pi / 2], P)
    assert not footprint_contact(DUCT, [1.0, 0.27, 0.0], P)
    assert footprint_contact(DUCT, [1.0, 0.27, 0.0], P, margin_m=0.02)


def test_invalid_inputs():
    with pytest.raises(ValueError, match="max_range_m"):
        UltrasonicSensor("l", 0.0, 0.0, 0.0, min_range_m=1.0, max_range_m=0.5)
    with pytest.raises(ValueError, match="pose"):
        ranges(DUCT, [1.0, 0.0], SENSORS)
    with pytest.raises(ValueError, match="centreline_m"):
        polyline_duct([(0.0, 0.0)], 0.5)

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Feature extraction from LaserScan / Odometry values: layouts, edge readings, wrap-around."""

import math

import numpy as np
import pytest

from qrl_nav.mdp.features import (
    LIDAR_ANGLES_RAD,
    FeatureConfig,
    lidar_features,
    observation,
    observation_from_messages,
    odom_pose,
    scan_indices,
    speed_features,
    wrap_angle,
    yaw_from_quaternion,
)
from qrl_nav.mdp.kinematics import DiffDrive
from qrl_nav.transport import msgs


def test_scan_indices_minus_pi_layout():
    # 360 rays from -pi: ray i at -pi + i deg; -45, 0, +45 deg are rays 135, 180, 225.
    indices = scan_indices(-math.pi, 2 * math.pi / 360, 360, LIDAR_ANGLES_RAD)
    assert indices.tolist() == [135, 180, 225]


def test_scan_indices_zero_to_two_pi_layout_wraps():
    # A 0..2pi scan (e.g. many real LiDARs): -45 deg is ray 315, found across the seam.
    indices = scan_indices(0.0, 2 * math.pi / 360, 360, LIDAR_ANGLES_RAD)
    assert indices.tolist() == [315, 0, 45]


def test_scan_indices_odd_ray_count_picks_nearest():
    # 7 rays from -pi, 51.4 deg apart: nearest to -45 deg is ray 3 (-25.7 deg) vs
    # ray 2 (-77.1 deg); 0 deg is ray 3 too (ray 3 sits at -pi + 3 * 2pi/7 = -0.449).
    increment = 2 * math.pi / 7
    indices = scan_indices(-math.pi, increment, 7, LIDAR_ANGLES_RAD)
    ray_angles = -math.pi + increment * np.arange(7)
    for wanted, index in zip(LIDAR_ANGLES_RAD, indices):
        distances = np.abs((ray_angles - wanted + math.pi) % (2 * math.pi) - math.pi)
        assert distances[index] == pytest.approx(distances.min())
    assert indices.tolist() == [3, 3, 4]


def test_scan_indices_three_ray_scan():
    assert scan_indices(-math.pi / 4, math.pi / 4, 3).tolist() == [0, 1, 2]


def test_scan_indices_one_ray_scan():
    assert scan_indices(0.0, 0.1, 1, (0.0,)).tolist() == [0]


@pytest.mark.parametrize('args, match', [
    ((-math.pi, 0.01, 0), 'at least one ray'),
    ((-math.pi, 0.0, 10), 'angle_increment'),
    ((-math.pi, math.nan, 10), 'angle_increment'),
    ((math.inf, 0.1, 10), 'angle_min'),
])
def test_scan_indices_rejects_bad_layout(args, match):
    with pytest.raises(ValueError, match=match):
        scan_indices(*args)


def test_a_clockwise_scan_gives_the_features_of_the_same_rays_counter_clockwise():
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.2, 6.0, 360)
    increment = 2 * math.pi / 360
    forward = lidar_features(ranges, -math.pi, increment, 5.0)
    # the same rays listed clockwise from just below +pi: ray i at pi - (i + 1) increments
    clockwise = lidar_features(ranges[::-1], math.pi - increment, -increment, 5.0)
    np.testing.assert_array_equal(clockwise, forward)
    indices = scan_indices(math.pi / 4, -math.pi / 4, 3).tolist()
    assert indices == [2, 1, 0]  # rays at +45, 0, -45 degrees; wanted -45, 0, +45
    with pytest.raises(ValueError, match='does not cover'):
        scan_indices(math.pi, -0.017, 21)  # 20 degrees clockwise from the back


def test_scan_indices_rejects_uncovered_angle():
    # A narrow scan of +-10 deg cannot give the +-45 deg readings.
    with pytest.raises(ValueError, match='does not cover'):
        scan_indices(-0.17, 0.017, 21)


def test_lidar_features_normalise_clip_and_inf():
    ranges = np.full(360, 2.5, dtype=np.float32)
    ranges[135], ranges[180], ranges[225] = np.inf, 7.0, -np.inf
    features = lidar_features(ranges, -math.pi, 2 * math.pi / 360, 5.0)
    assert features.dtype == np.float32 and features.shape == (3,)
    assert features.tolist() == [1.0, 1.0, 0.0]
    ranges[135], ranges[180], ranges[225] = 1.0, 2.5, 0.0
    assert lidar_features(ranges, -math.pi, 2 * math.pi / 360, 5.0).tolist() == pytest.approx(
        [0.2, 0.5, 0.0])


def test_lidar_features_nan_names_the_ray():
    ranges = np.ones(360)
    ranges[10] = np.nan  # not a selected ray: ignored
    lidar_features(ranges, -math.pi, 2 * math.pi / 360, 5.0)
    ranges[225] = np.nan
    with pytest.raises(ValueError, match=r'^LaserScan ray 225 \(angle 0\.7854 rad\) is NaN, an '
                                         r'invalid reading$'):
        lidar_features(ranges, -math.pi, 2 * math.pi / 360, 5.0)


def test_lidar_features_at_other_angles():
    ranges = np.arange(360, dtype=np.float32) / 100  # ray i reads i cm
    angles = (-math.pi / 2, math.pi / 2)  # rays 90 and 270
    assert lidar_features(ranges, -math.pi, 2 * math.pi / 360, 5.0, angles).tolist() == (
        pytest.approx([0.18, 0.54]))


@pytest.mark.parametrize('angle, expected', [
    (0.0, 0.0), (math.pi, -math.pi), (-math.pi, -math.pi), (3 * math.pi / 2, -math.pi / 2),
    (-3 * math.pi / 2, math.pi / 2), (2 * math.pi, 0.0), (7.0, 7.0 - 2 * math.pi),
    (-1e-17 - math.pi, -math.pi),
    # one ulp below -pi: the fmod lands one ulp below 2 pi, which rounds to 2 pi, and the
    # sum would be +pi without the half-open interval's last correction
    (math.nextafter(-math.pi, -math.inf), -math.pi)])
def test_wrap_angle(angle, expected):
    wrapped = wrap_angle(angle)
    assert -math.pi <= wrapped < math.pi
    assert wrapped == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.0, math.pi / 2, 3.1, -3.1])
def test_yaw_from_quaternion(yaw):
    quaternion = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    assert yaw_from_quaternion(*quaternion) == pytest.approx(yaw)
    # Scale invariant: an unnormalised quaternion gives the same yaw.
    assert yaw_from_quaternion(*(3.0 * q for q in quaternion)) == pytest.approx(yaw)


def test_yaw_from_quaternion_ignores_roll_and_rejects_zero():
    # Roll of 0.2 about x, then yaw 1.0 about z: q = qz * qx.
    cz, sz, cx, sx = math.cos(0.5), math.sin(0.5), math.cos(0.1), math.sin(0.1)
    quaternion = (cz * sx, sz * sx, sz * cx, cz * cx)
    assert yaw_from_quaternion(*quaternion) == pytest.approx(1.0)
    # half a turn about y only: upside down, facing backwards (x -> -x)
    assert yaw_from_quaternion(0.0, 1.0, 0.0, 0.0) == -math.pi
    with pytest.raises(ValueError, match=r'quaternion \(0.0, 0.0, 0.0, 0.0\) has no orientation'):
        yaw_from_quaternion(0.0, 0.0, 0.0, 0.0)


def test_speed_features_bounds():
    drive = DiffDrive()
    assert speed_features(0.0, 0.0, drive) == (0.0, 0.5)
    assert speed_features(0.35, 0.0, drive) == pytest.approx((1.0, 0.5))
    assert speed_features(0.175, 0.35 / 0.23, drive) == pytest.approx((0.5, 0.75))
    assert speed_features(0.175, -0.35 / 0.23, drive) == pytest.approx((0.5, 0.25))
    # Out of range (reversing, faster than the wheel bound) is clipped.
    assert speed_features(-0.1, 100.0, drive) == (0.0, 1.0)
    assert speed_features(1.0, -100.0, drive) == (1.0, 0.0)


def test_observation_layout():
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[180] = 1.25
    obs = observation(ranges, -math.pi, 2 * math.pi / 360, 4.0, 0.35, 0.0, FeatureConfig())
    assert obs.dtype == np.float32 and obs.shape == (6,)
    assert obs.tolist() == pytest.approx([1.0, 0.25, 1.0, 4.0 - 2 * math.pi, 1.0, 0.5])
    for index, name in enumerate(('yaw_rad', 'linear_mps', 'angular_radps')):
        values = [4.0, 0.35, 0.0]
        values[index] = math.inf
        with pytest.raises(ValueError, match=rf'^{name} must be finite, got inf$'):
            observation(ranges, -math.pi, 2 * math.pi / 360, *values)


def test_observation_uses_the_configs_angles_and_drive():
    ranges = np.arange(360, dtype=np.float32) / 100  # ray i reads i cm
    drive = DiffDrive(wheel_radius_m=0.07)  # v_max 0.7 m/s
    config = FeatureConfig(lidar_angles_rad=(-math.pi / 2, 0.0, math.pi / 2, math.pi / 4, 1.0),
                           drive=drive)
    obs = observation(ranges, -math.pi, 2 * math.pi / 360, 1.0, 0.35, 0.0, config)
    assert obs.shape == (8,)
    ray_of_1_rad = 180 + round(math.degrees(1.0))
    assert obs.tolist() == pytest.approx([0.18, 0.36, 0.54, 0.45, ray_of_1_rad / 500, 1.0, 0.5,
                                          0.5])


def test_feature_config_max_range():
    ranges = np.full(8, 2.0)
    obs = observation(ranges, -math.pi, math.pi / 4, 0.0, 0.0, 0.0, FeatureConfig(max_range_m=4.0))
    assert obs[:3].tolist() == [0.5, 0.5, 0.5]
    with pytest.raises(ValueError, match='max_range_m'):
        FeatureConfig(max_range_m=0.0)
    assert FeatureConfig(max_range_m=0.5).max_range_m == 0.5  # short ranges are allowed


def test_observation_from_messages_reads_pose_twist_and_scan():
    scan = msgs.LaserScan(angle_min=0.0, angle_increment=math.pi / 4, angle_max=7 * math.pi / 4,
                          range_max=5.0, ranges=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 0.5])
    odom = msgs.Odometry()
    odom.pose.pose.position.x, odom.pose.pose.position.y = 1.5, -2.5
    yaw = 2.0
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(
        yaw / 2)
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = 0.175, 0.35 / 0.23
    assert odom_pose(odom) == pytest.approx((1.5, -2.5, yaw))
    # rays at 0..2pi: -45 deg is ray 7 (0.5 m), ahead ray 0 (1 m), +45 deg ray 1 (2 m)
    obs = observation_from_messages(scan, odom, FeatureConfig(max_range_m=4.0))
    assert obs.tolist() == pytest.approx([0.125, 0.25, 0.5, yaw, 0.5, 0.75])

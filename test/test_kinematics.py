# SPDX-License-Identifier: Apache-2.0
"""Differential-drive kinematics: REP 103 signs, round trip, the Kobuki defaults."""

import math

import pytest

from qrl_nav.mdp.kinematics import DiffDrive, twist_to_wheels, wheels_to_twist

R_M, L_M = 0.035, 0.23


def test_straight_and_turn_signs():
    assert wheels_to_twist(10.0, 10.0, R_M, L_M) == pytest.approx((0.35, 0.0))
    linear_mps, angular_radps = wheels_to_twist(0.0, 10.0, R_M, L_M)
    assert linear_mps == pytest.approx(0.175)
    # Right wheel faster turns left: counter-clockwise, positive (REP 103).
    assert angular_radps == pytest.approx(0.35 / 0.23) and angular_radps > 0
    assert wheels_to_twist(5.0, -5.0, R_M, L_M) == pytest.approx((0.0, -0.35 / 0.23))


@pytest.mark.parametrize('left, right', [(0.0, 0.0), (10.0, 0.0), (3.3, 7.1), (-2.0, 9.5)])
def test_round_trip(left, right):
    twist = wheels_to_twist(left, right, R_M, L_M)
    assert twist_to_wheels(*twist, R_M, L_M) == pytest.approx((left, right))


def test_twist_to_wheels_pure_rotation():
    left, right = twist_to_wheels(0.0, 1.0, R_M, L_M)
    assert left == pytest.approx(-right) and right == pytest.approx(0.115 / 0.035)


def test_diff_drive_defaults_and_bounds():
    drive = DiffDrive()
    assert (drive.wheel_radius_m, drive.wheel_separation_m, drive.base_radius_m) == (
        0.035, 0.23, 0.176)
    assert drive.linear_speed_max_mps == pytest.approx(0.35)
    assert drive.angular_speed_max_radps == pytest.approx(2 * 0.35 / 0.23)
    with pytest.raises(ValueError, match='wheel_radius_m'):
        DiffDrive(wheel_radius_m=0.0)
    with pytest.raises(ValueError, match='wheel_speed_max_radps'):
        DiffDrive(wheel_speed_max_radps=-1.0)
    with pytest.raises(ValueError, match='wheel_separation_m'):
        DiffDrive(wheel_separation_m=math.nan)

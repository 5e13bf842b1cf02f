# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Differential-drive kinematics: REP 103 signs, round trip, the Kobuki defaults."""

import math

import numpy as np
import pytest

from qrl_nav.mdp.kinematics import (
    ACTION_PERIOD_S,
    DiffDrive,
    clip_wheels,
    physics_steps,
    twist_command,
    twist_to_wheels,
    wheels_to_twist,
)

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
    with pytest.raises(ValueError, match=r'^wheel_speed_max_radps must be finite and above '
                                         r'wheel_speed_min_radps, got 0\.0\.\.-1\.0$'):
        DiffDrive(wheel_speed_max_radps=-1.0)
    with pytest.raises(ValueError, match='wheel_speed_max_radps'):  # an empty range
        DiffDrive(wheel_speed_min_radps=4.0, wheel_speed_max_radps=4.0)
    with pytest.raises(ValueError, match='wheel_separation_m'):
        DiffDrive(wheel_separation_m=math.nan)


def test_clip_wheels_bounds_rounds_to_float32_and_refuses_nan():
    assert clip_wheels(12.0, -3.0) == (10.0, 0.0)
    assert clip_wheels(1.1, 2.2) == (float(np.float32(1.1)), float(np.float32(2.2)))
    assert clip_wheels(1.1, 2.2) != (1.1, 2.2)  # float32, as MazeEnv applies them
    narrow = DiffDrive(wheel_speed_min_radps=-2.0, wheel_speed_max_radps=3.0)
    assert clip_wheels(-5.0, 5.0, narrow) == (-2.0, 3.0)
    assert clip_wheels(math.nan, 1.0) is None
    assert clip_wheels(1.0, math.nan) is None


def test_twist_command_is_the_clipped_inverse_kinematics():
    assert twist_command(0.35, 0.0) == (10.0, 10.0)
    # 0.1 m/s forward and 0.5 rad/s left: (v -+ w L / 2) / r
    assert twist_command(0.1, 0.5) == pytest.approx(((0.1 - 0.0575) / R_M, (0.1 + 0.0575) / R_M))
    assert twist_command(0.0, 1.0) == (0.0, pytest.approx(0.115 / R_M))  # left wheel clipped
    wide = DiffDrive(wheel_radius_m=0.05, wheel_separation_m=0.4)
    assert twist_command(0.1, 0.5, wide) == pytest.approx((0.0, 4.0))
    slow = DiffDrive(wheel_speed_max_radps=2.0)
    assert twist_command(0.35, 0.0, slow) == (2.0, 2.0)  # the drive's own bounds
    assert twist_command(math.nan, 0.0) is None


@pytest.mark.parametrize('physics_dt_s, steps', [(0.01, 50), (0.02, 25), (0.005, 100),
                                                  (0.5, 1)])  # one step: the bound
def test_an_action_is_a_whole_number_of_physics_steps(physics_dt_s, steps):
    assert physics_steps(ACTION_PERIOD_S, physics_dt_s) == steps


@pytest.mark.parametrize('physics_dt_s', [0.03, 0.0, -0.01, math.nan, math.inf, 0.6])
def test_a_physics_step_that_does_not_divide_an_action_is_refused(physics_dt_s):
    with pytest.raises(ValueError, match='physics_dt_s'):
        physics_steps(ACTION_PERIOD_S, physics_dt_s)

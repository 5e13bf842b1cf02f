# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Differential-drive kinematics: wheel angular speeds <-> body twist (REP 103).

How long an action holds its wheel command is here too (``ACTION_PERIOD_S``, in whole
physics steps: :func:`physics_steps`).

Conventions: x forward, y left, z up; a positive angular speed turns counter-clockwise
(left), so a right wheel faster than the left one gives a positive angular speed.
"""

from dataclasses import dataclass
import math

import numpy as np

from qrl_nav.errors import ConfigError


@dataclass(frozen=True)
class DiffDrive:
    """
    Geometry and wheel-speed bounds of the robot (TurtleBot 2 / Kobuki).

    The one place these defaults live: the simulator, the environment and the ROS nodes'
    parameters all take them from here.
    """

    wheel_radius_m: float = 0.035
    wheel_separation_m: float = 0.23
    base_radius_m: float = 0.176
    wheel_speed_min_radps: float = 0.0
    wheel_speed_max_radps: float = 10.0

    def __post_init__(self) -> None:
        """
        Reject geometry that would divide by zero or give an empty action range.

        :raises ConfigError: (a ValueError) naming the bad field
        """
        for name in ('wheel_radius_m', 'wheel_separation_m', 'base_radius_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{name} must be a positive finite number, got {value!r}')
        if not (math.isfinite(self.wheel_speed_min_radps)
                and math.isfinite(self.wheel_speed_max_radps)
                and self.wheel_speed_max_radps > self.wheel_speed_min_radps):
            raise ConfigError(
                'wheel_speed_max_radps must be finite and above wheel_speed_min_radps, got '
                f'{self.wheel_speed_min_radps!r}..{self.wheel_speed_max_radps!r}')

    @property
    def linear_speed_max_mps(self) -> float:
        """Forward speed with both wheels at the maximum: r * w_max."""
        return self.wheel_radius_m * self.wheel_speed_max_radps

    @property
    def angular_speed_max_radps(self) -> float:
        """Turn rate with the wheels at +w_max and -w_max: 2 r w_max / L."""
        return 2.0 * self.wheel_radius_m * self.wheel_speed_max_radps / self.wheel_separation_m


def wheels_to_twist(left_radps: float, right_radps: float, wheel_radius_m: float,
                    wheel_separation_m: float) -> tuple[float, float]:
    """
    Body twist of a differential drive from its wheel angular speeds.

    :param left_radps: left wheel angular speed (rad/s, positive drives forward)
    :param right_radps: right wheel angular speed (rad/s, positive drives forward)
    :param wheel_radius_m: wheel radius r (m)
    :param wheel_separation_m: distance L between the wheel contact points (m)
    :return: (linear_mps, angular_radps) = (r (wl + wr) / 2, r (wr - wl) / L)
    """
    linear_mps = wheel_radius_m * (left_radps + right_radps) / 2.0
    angular_radps = wheel_radius_m * (right_radps - left_radps) / wheel_separation_m
    return float(linear_mps), float(angular_radps)


def twist_to_wheels(linear_mps: float, angular_radps: float, wheel_radius_m: float,
                    wheel_separation_m: float) -> tuple[float, float]:
    """
    Wheel angular speeds that realise a body twist (inverse of :func:`wheels_to_twist`).

    No clipping here: callers that must respect wheel-speed bounds clip the result.

    :param linear_mps: forward speed (m/s)
    :param angular_radps: turn rate (rad/s, counter-clockwise positive)
    :param wheel_radius_m: wheel radius r (m)
    :param wheel_separation_m: distance L between the wheel contact points (m)
    :return: (left_radps, right_radps) = ((v - w L / 2) / r, (v + w L / 2) / r)
    """
    half_track_mps = angular_radps * wheel_separation_m / 2.0
    left_radps = (linear_mps - half_track_mps) / wheel_radius_m
    right_radps = (linear_mps + half_track_mps) / wheel_radius_m
    return float(left_radps), float(right_radps)


_DRIVE = DiffDrive()


def clip_wheels(left_radps: float, right_radps: float,
                drive: DiffDrive = _DRIVE) -> tuple[float, float] | None:
    """
    Clip wheel speeds to the drive's bounds and round them to float32, as MazeEnv applies them.

    :param left_radps: left wheel speed (rad/s)
    :param right_radps: right wheel speed (rad/s)
    :param drive: wheel-speed bounds
    :return: the applied (left, right), or None if either is NaN
    """
    wheels = np.array([left_radps, right_radps], dtype=np.float64)
    if np.isnan(wheels).any():
        return None
    wheels = np.clip(wheels, drive.wheel_speed_min_radps, drive.wheel_speed_max_radps)
    left, right = wheels.astype(np.float32)
    return float(left), float(right)


def twist_command(linear_mps: float, angular_radps: float,
                  drive: DiffDrive = _DRIVE) -> tuple[float, float] | None:
    """
    Wheel speeds the sim applies for a body twist (kinematics, then :func:`clip_wheels`).

    :param linear_mps: forward speed (m/s)
    :param angular_radps: yaw rate (rad/s)
    :param drive: geometry and bounds
    :return: (left, right) rad/s, or None for a NaN command
    """
    left, right = twist_to_wheels(linear_mps, angular_radps, drive.wheel_radius_m,
                                  drive.wheel_separation_m)
    return clip_wheels(left, right, drive)


ACTION_PERIOD_S = 0.5
"""How long one action's wheel command is held: the MDP's time step (sim time, s)."""


def physics_steps(period_s: float, physics_dt_s: float) -> int:
    """
    Return how many physics steps of ``physics_dt_s`` make ``period_s`` of sim time.

    :raises ValueError: unless ``physics_dt_s`` is positive, finite and divides the period
        into a whole number of steps (to 1e-9 s)
    """
    if not (math.isfinite(physics_dt_s) and 0.0 < physics_dt_s <= period_s):
        raise ValueError(f'physics_dt_s must be in (0, {period_s}], got {physics_dt_s!r}')
    steps = round(period_s / physics_dt_s)
    if abs(steps * physics_dt_s - period_s) > 1e-9:
        raise ValueError(f'physics_dt_s {physics_dt_s} does not divide {period_s} s into '
                         f'whole physics steps (e.g. 0.01 or 0.02)')
    return steps

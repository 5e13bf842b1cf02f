# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's six observation features from a LaserScan and an Odometry (pure numpy).

The same functions serve the in-process environment (``sim_node.env``) and the ROS nodes
that read ``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry``, so a transition observed
over topics equals the one the environment computes.

Features (all float32):

====  ==========================  ===========  ==============================================
name  meaning                     range        normalisation
====  ==========================  ===========  ==============================================
f1    LiDAR range at -pi/4        [0, 1]       range / max_range_m, clipped; +inf -> 1
f2    LiDAR range at 0 (ahead)    [0, 1]       as f1
f3    LiDAR range at +pi/4        [0, 1]       as f1
f4    yaw (z orientation)         [-pi, pi)    none: the wrapped angle in radians
f5    linear speed                [0, 1]       v / (r w_max), clipped
f6    angular speed               [0, 1]       (omega + omega_max) / (2 omega_max), clipped,
                                               omega_max = 2 r w_max / L
====  ==========================  ===========  ==============================================
"""

from dataclasses import dataclass, field
import functools
import math

import numpy as np

from qrl_nav.mdp.kinematics import DiffDrive

# The paper's three LiDAR directions, relative to the robot's heading (REP 103: +left).
LIDAR_ANGLES_RAD = (-math.pi / 4, 0.0, math.pi / 4)

_TWO_PI = 2.0 * math.pi
_DEFAULT_DRIVE = DiffDrive()  # module-level: a frozen default shared by every call


@dataclass(frozen=True)
class FeatureConfig:
    """How raw sensor readings become features."""

    max_range_m: float = 5.0
    """LiDAR range that maps to 1.0; longer readings and no-return (+inf) are clipped."""
    lidar_angles_rad: tuple = LIDAR_ANGLES_RAD
    """Directions of f1..f3 relative to the heading (rad, counter-clockwise positive)."""
    drive: DiffDrive = field(default_factory=DiffDrive)
    """Wheel geometry and bounds that define the speed normalisation of f5 and f6."""

    def __post_init__(self) -> None:
        """Reject a max range that would divide by zero."""
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0.0):
            raise ValueError(f'max_range_m must be positive and finite, got {self.max_range_m!r}')


def wrap_angle(angle_rad: float) -> float:
    """
    Wrap an angle into [-pi, pi).

    :param angle_rad: any finite angle (rad)
    :return: the equivalent angle in [-pi, pi)
    """
    wrapped = math.fmod(angle_rad + math.pi, _TWO_PI)
    if wrapped < 0.0:
        wrapped += _TWO_PI
    wrapped -= math.pi
    # fmod/addition rounding can land exactly on +pi; the interval is half-open.
    if wrapped >= math.pi:
        wrapped -= _TWO_PI
    return wrapped


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """
    Yaw (rotation about z) of a quaternion, as in tf2's getYaw.

    The formula is scale invariant, so an unnormalised quaternion gives the same yaw.

    :param x: quaternion x
    :param y: quaternion y
    :param z: quaternion z
    :param w: quaternion w
    :return: yaw in [-pi, pi)
    :raises ValueError: for a zero or non-finite quaternion
    """
    norm_sq = x * x + y * y + z * z + w * w
    if not (math.isfinite(norm_sq) and norm_sq > 0.0):
        raise ValueError(f'quaternion ({x}, {y}, {z}, {w}) has no orientation')
    sin_yaw = 2.0 * (w * z + x * y)
    cos_yaw = w * w + x * x - y * y - z * z
    return wrap_angle(math.atan2(sin_yaw, cos_yaw))


@functools.lru_cache(maxsize=64)
def _scan_indices_cached(angle_min: float, angle_increment: float, n_rays: int,
                         angles_rad: tuple) -> tuple:
    ray_angles = angle_min + angle_increment * np.arange(n_rays, dtype=np.float64)
    indices = []
    for wanted in angles_rad:
        # Angular distance on the circle, so 0..2pi and -pi..pi layouts both work and a
        # wanted angle near the seam finds the ray on the other side.
        offset = np.mod(ray_angles - wanted + math.pi, _TWO_PI) - math.pi
        index = int(np.argmin(np.abs(offset)))
        # A partial scan (e.g. 180 degrees) may not see the wanted direction at all;
        # returning its edge ray would be a silently wrong feature.
        if abs(offset[index]) > abs(angle_increment) + 1e-9:
            raise ValueError(
                f'the scan does not cover angle {wanted:.4f} rad (angle_min {angle_min:.4f}, '
                f'increment {angle_increment:.6f}, {n_rays} rays)')
        indices.append(index)
    return tuple(indices)


def scan_indices(angle_min: float, angle_increment: float, n_rays: int,
                 angles_rad: tuple = LIDAR_ANGLES_RAD) -> np.ndarray:
    """
    Index of the ray nearest each wanted angle, for any LaserScan layout.

    Ray ``i`` points at ``angle_min + i * angle_increment`` (the LaserScan convention);
    angles are compared on the circle, so -pi..pi, 0..2pi and wrap-around layouts, any
    ray count and clockwise scans (a negative increment) work. Results are cached per
    layout (nodes call this every message).

    :param angle_min: angle of ray 0 (rad)
    :param angle_increment: angle between consecutive rays (rad; < 0: a clockwise scan)
    :param n_rays: number of rays (>= 1)
    :param angles_rad: wanted directions relative to the sensor's x axis (rad)
    :return: int64 array of indices, one per wanted angle
    :raises ValueError: for n_rays < 1, a zero or non-finite increment or
        angle_min, or a wanted angle farther than one increment from every ray
    """
    n_rays = int(n_rays)
    if n_rays < 1:
        raise ValueError(f'a scan needs at least one ray, got n_rays={n_rays}')
    if not (math.isfinite(angle_increment) and angle_increment != 0.0):
        raise ValueError(f'angle_increment must be non-zero and finite, got {angle_increment!r}')
    if not math.isfinite(angle_min):
        raise ValueError(f'angle_min must be finite, got {angle_min!r}')
    indices = _scan_indices_cached(float(angle_min), float(angle_increment), n_rays,
                                   tuple(float(angle) for angle in angles_rad))
    return np.array(indices, dtype=np.int64)


def lidar_features(ranges, angle_min: float, angle_increment: float, max_range_m: float,
                   angles_rad: tuple = LIDAR_ANGLES_RAD) -> np.ndarray:
    """
    Normalised LiDAR readings f1..f3 at the wanted angles.

    ``range / max_range_m`` clipped to [0, 1]; +inf (no return within range, REP 117)
    -> 1.0; -inf (object closer than range_min) -> 0.0.

    :param ranges: LaserScan ``ranges`` (any sequence of floats)
    :param angle_min: LaserScan ``angle_min`` (rad)
    :param angle_increment: LaserScan ``angle_increment`` (rad)
    :param max_range_m: range that maps to 1.0 (m)
    :param angles_rad: wanted directions (rad)
    :return: float32 array of shape (len(angles_rad),) in [0, 1]
    :raises ValueError: if a selected ray is NaN (an invalid reading, REP 117); the caller
        decides whether to drop the scan
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    indices = scan_indices(angle_min, angle_increment, ranges.shape[0], angles_rad)
    selected = ranges[indices]
    if np.isnan(selected).any():
        bad = int(indices[np.flatnonzero(np.isnan(selected))[0]])
        raise ValueError(
            f'LaserScan ray {bad} (angle {angle_min + bad * angle_increment:.4f} rad) is NaN, '
            'an invalid reading')
    # +inf / max -> inf -> clipped to 1; -inf -> clipped to 0: the REP 117 meanings.
    return np.clip(selected / max_range_m, 0.0, 1.0).astype(np.float32)


def speed_features(linear_mps: float, angular_radps: float,
                   drive: DiffDrive = _DEFAULT_DRIVE) -> tuple[float, float]:
    """
    Speed features f5, f6 normalised to [0, 1] from the wheel-speed bounds.

    The paper only says "normalised to [0, 1]"; this is the reading used here:

    - f5 = v / v_max, clipped to [0, 1], with v_max = r w_max (both wheels at w_max);
      reversing (v < 0) reads as 0.
    - f6 = (omega + omega_max) / (2 omega_max), clipped to [0, 1], with
      omega_max = 2 r w_max / L (wheels at +w_max and -w_max), so 0.5 means no turn and
      values above 0.5 a counter-clockwise (left) turn. With wheel speeds in [0, w_max]
      the reachable range is [0.25, 0.75].

    :param linear_mps: forward speed from odometry twist (m/s)
    :param angular_radps: yaw rate from odometry twist (rad/s)
    :param drive: wheel geometry and bounds
    :return: (f5, f6)
    """
    linear_max_mps = drive.linear_speed_max_mps
    angular_max_radps = drive.angular_speed_max_radps
    f5 = min(max(linear_mps / linear_max_mps, 0.0), 1.0)
    f6 = min(max((angular_radps + angular_max_radps) / (2.0 * angular_max_radps), 0.0), 1.0)
    return float(f5), float(f6)


def observation(ranges, angle_min: float, angle_increment: float, yaw_rad: float,
                linear_mps: float, angular_radps: float,
                config: FeatureConfig = FeatureConfig()) -> np.ndarray:
    """
    Compute the six-feature observation [f1, f2, f3, f4, f5, f6] (see the module table).

    :param ranges: LaserScan ``ranges`` (m)
    :param angle_min: LaserScan ``angle_min`` (rad)
    :param angle_increment: LaserScan ``angle_increment`` (rad)
    :param yaw_rad: robot yaw (rad, any value; wrapped into [-pi, pi))
    :param linear_mps: body-frame forward speed (m/s), odometry ``twist.linear.x``
    :param angular_radps: body-frame yaw rate (rad/s), odometry ``twist.angular.z``
    :param config: normalisation settings
    :return: float32 array of shape (6,)
    :raises ValueError: for a NaN selected LiDAR ray or a non-finite yaw or speed
    """
    for name, value in (('yaw_rad', yaw_rad), ('linear_mps', linear_mps),
                        ('angular_radps', angular_radps)):
        if not math.isfinite(value):
            raise ValueError(f'{name} must be finite, got {value!r}')
    lidar = lidar_features(ranges, angle_min, angle_increment, config.max_range_m,
                           config.lidar_angles_rad)
    f5, f6 = speed_features(linear_mps, angular_radps, config.drive)
    obs = np.empty(lidar.shape[0] + 3, dtype=np.float32)
    obs[:lidar.shape[0]] = lidar
    obs[-3:] = (wrap_angle(yaw_rad), f5, f6)
    return obs


def odom_pose(odom) -> tuple[float, float, float]:
    """
    Return (x, y, yaw) of an Odometry message's pose.

    :param odom: ``nav_msgs/Odometry``
    :return: position (m) and yaw (rad) in the odom frame
    :raises ValueError: for a zero or non-finite orientation
    """
    pose = odom.pose.pose
    q = pose.orientation
    return float(pose.position.x), float(pose.position.y), yaw_from_quaternion(q.x, q.y, q.z,
                                                                               q.w)


def observation_from_messages(scan, odom, config: FeatureConfig) -> np.ndarray:
    """
    Compute the six features from a LaserScan and an Odometry.

    :param scan: ``sensor_msgs/LaserScan`` (any layout; +inf = no return)
    :param odom: ``nav_msgs/Odometry`` with the body-frame twist
    :param config: feature normalisation (max range, angles, drive)
    :return: float32 array of shape (6,)
    :raises ValueError: for a NaN selected ray, a scan that does not cover the angles, an
        empty scan, or a non-finite pose or twist
    """
    _, _, yaw = odom_pose(odom)
    twist = odom.twist.twist
    return observation(scan.ranges, float(scan.angle_min), float(scan.angle_increment), yaw,
                       float(twist.linear.x), float(twist.angular.z), config)

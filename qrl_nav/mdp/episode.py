# SPDX-License-Identifier: Apache-2.0
"""
Observations and transitions from ROS messages, computed as ``sim_node.env.MazeEnv`` does.

The agent and trainer nodes turn ``sensor_msgs/LaserScan`` + ``nav_msgs/Odometry`` into the
six features with :func:`qrl_nav.mdp.features.observation` (any LaserScan layout), and the
trainer turns consecutive observations into transitions with
:func:`qrl_nav.mdp.reward.step_reward` and the environment's episode rules: success when the
robot is within the goal radius (checked first), collision when ``/collision`` says so,
truncation after ``max_steps`` actions. Pure functions and one small class; no middleware.
"""

from dataclasses import dataclass
import math
import time

import numpy as np

from qrl_nav.mdp.features import FeatureConfig, observation, yaw_from_quaternion
from qrl_nav.mdp.kinematics import DiffDrive, twist_to_wheels
from qrl_nav.mdp.reward import RewardConfig, step_reward

_DRIVE = DiffDrive()
_REWARD = RewardConfig()


def stamp_ns(header) -> int:
    """
    Return a message header's stamp in integer nanoseconds.

    :param header: a ``std_msgs/Header`` (either backend)
    :return: ``sec * 1e9 + nanosec``
    """
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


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


WHEEL_PARAMETERS = ('wheel_radius_m', 'wheel_separation_m', 'wheel_speed_min_radps',
                    'wheel_speed_max_radps')


def declare_drive_parameters(node, names: tuple[str, ...] = WHEEL_PARAMETERS) -> DiffDrive:
    """
    Declare a node's drive parameters with :class:`DiffDrive`'s defaults.

    :param node: the node (either backend) that declares them
    :param names: the DiffDrive fields to expose as parameters
    :return: the DiffDrive the parameters describe
    """
    return DiffDrive(**{name: node.declare_parameter(name, getattr(_DRIVE, name)).value
                        for name in names})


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


@dataclass(frozen=True)
class Observation:
    """One observation as the trainer sees it."""

    stamp_ns: int  # sim time of the scan, odom and collision
    features: np.ndarray  # (6,) float32
    pose: tuple[float, float, float]  # (x, y, yaw) in the maze frame
    collided: bool  # contact during the action that led here


@dataclass(frozen=True)
class Transition:
    """(s, a, r, s', terminated) plus what the log needs."""

    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    success: bool
    collision: bool
    distance_m: float


class EpisodeTracker:
    """Reward and episode end of consecutive observations, by ``MazeEnv.step``'s rules."""

    def __init__(self, goal_xy: tuple[float, float], goal_radius_m: float,
                 max_steps: int, reward: RewardConfig = _REWARD) -> None:
        self.goal_xy = (float(goal_xy[0]), float(goal_xy[1]))
        self.goal_radius_m = float(goal_radius_m)
        self.max_steps = int(max_steps)
        self.reward = reward
        self.current: Observation | None = None
        self.distance_m = math.nan
        self.steps = 0

    def goal_distance_m(self, pose: tuple[float, float, float]) -> float:
        return math.hypot(pose[0] - self.goal_xy[0], pose[1] - self.goal_xy[1])

    def start(self, first: Observation) -> None:
        """Begin an episode at its first observation (the one after the reset)."""
        self.current = first
        self.distance_m = self.goal_distance_m(first.pose)
        self.steps = 0

    def step(self, action: np.ndarray, following: Observation) -> Transition:
        """
        Account for one action and the observation it led to.

        :param action: the wheel speeds applied (float32, shape (2,))
        :param following: the next observation
        :return: the transition
        """
        if self.current is None:
            raise RuntimeError('EpisodeTracker.step before start')
        previous_distance_m = self.distance_m
        self.distance_m = self.goal_distance_m(following.pose)
        reached = self.distance_m <= self.goal_radius_m
        reward = step_reward(previous_distance_m, self.distance_m, reached, following.collided,
                             self.reward)
        self.steps += 1
        terminated = reached or following.collided
        truncated = (not terminated) and self.steps >= self.max_steps
        transition = Transition(
            obs=self.current.features, action=np.asarray(action, dtype=np.float32),
            reward=reward, next_obs=following.features, terminated=terminated,
            truncated=truncated, success=reached,
            collision=following.collided and not reached, distance_m=self.distance_m)
        self.current = following
        return transition


class Throttle:
    """Let a message through at most once per ``period_s`` per key (throttled logging)."""

    def __init__(self, period_s: float = 1.0, clock=time.monotonic) -> None:
        self.period_s = period_s
        self.clock = clock
        self.last: dict[str, float] = {}

    def __call__(self, key: str) -> bool:
        now = self.clock()
        if now - self.last.get(key, -math.inf) < self.period_s:
            return False
        self.last[key] = now
        return True


def replay_in_env(obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                  next_obs: np.ndarray, dones: np.ndarray, maze: str = '3x3',
                  max_steps: int = 100, scan_rays: int = 360) -> dict:
    """
    Replay recorded transitions' actions in ``MazeEnv`` and compare what it computes.

    Episodes start at the maze start and end after a terminal transition or ``max_steps``
    transitions, as trainer_node runs them. Used to check topic training against the
    in-process environment.

    :param obs: (N, 6) observations s
    :param actions: (N, 2) wheel speeds a
    :param rewards: (N,) rewards r
    :param next_obs: (N, 6) next observations s'
    :param dones: (N,) terminated flags
    :param maze: maze name
    :param max_steps: the episode step limit of the recording
    :param scan_rays: LiDAR rays of the recording's sim
    :return: ``{'transitions', 'episodes', 'obs_error', 'next_obs_error', 'reward_error',
        'done_mismatches'}`` (errors are maximum absolute differences)
    """
    from sim_node.env import MazeEnv

    env = MazeEnv(maze, max_steps=max_steps, scan_rays=scan_rays)
    errors = {'transitions': len(actions), 'episodes': 0, 'obs_error': 0.0,
              'next_obs_error': 0.0, 'reward_error': 0.0, 'done_mismatches': 0}
    current, steps = None, 0
    try:
        for index in range(len(actions)):
            if current is None:
                current, _ = env.reset()
                errors['episodes'] += 1
                steps = 0
            errors['obs_error'] = max(errors['obs_error'],
                                      float(np.abs(current - obs[index]).max()))
            current, reward, terminated, truncated, _ = env.step(actions[index])
            steps += 1
            errors['next_obs_error'] = max(errors['next_obs_error'],
                                           float(np.abs(current - next_obs[index]).max()))
            errors['reward_error'] = max(errors['reward_error'],
                                         abs(float(reward) - float(rewards[index])))
            errors['done_mismatches'] += int(bool(terminated) != bool(dones[index]))
            if terminated or truncated or steps >= max_steps:
                current = None
    finally:
        env.close()
    return errors

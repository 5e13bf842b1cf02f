# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The episode rules of the paper's task, in one place: reward, termination, success.

:class:`Episode` is the one step rule that every loop uses: ``sim_node.env.MazeEnv.step``
in-process, and through :class:`EpisodeTracker` the topic trainer (``trainer_node``) and
offline training from bags. After each action, with ``d`` the distance from the robot's
base to the goal centre:

- success when ``d <= goal_radius_m`` (checked first, so touching a wall inside the goal
  disc is a success);
- collision when the action touched a wall or an obstacle (the simulator reports it);
- the reward is :func:`qrl_nav.mdp.reward.step_reward` of the old and new ``d``;
- terminated on success or collision; truncated (not terminal for learning) after
  ``max_steps`` actions.
"""

from dataclasses import dataclass
import math

import numpy as np

from qrl_nav.mdp.reward import RewardConfig, step_reward

_REWARD = RewardConfig()


@dataclass(frozen=True)
class StepOutcome:
    """What one action did to the episode."""

    reward: float
    terminated: bool  # success or collision: no bootstrapping past this step
    truncated: bool  # step limit reached without terminating
    success: bool  # within the goal radius
    collision: bool  # touched a wall or an obstacle outside the goal
    distance_m: float  # distance to the goal centre after the action


class Episode:
    """Distance bookkeeping and the step rule of one episode (see the module docstring)."""

    def __init__(self, goal_xy: tuple[float, float], goal_radius_m: float, max_steps: int,
                 reward: RewardConfig = _REWARD) -> None:
        """
        Describe the task; call :meth:`start` before the first :meth:`step`.

        :param goal_xy: goal centre (m, maze frame)
        :param goal_radius_m: success radius (m)
        :param max_steps: actions before truncation
        :param reward: reward reading (:class:`~qrl_nav.mdp.reward.RewardConfig`)
        """
        self.goal_xy = (float(goal_xy[0]), float(goal_xy[1]))
        self.goal_radius_m = float(goal_radius_m)
        self.max_steps = int(max_steps)
        self.reward = reward
        self.distance_m = math.nan
        self.steps = 0

    def goal_distance_m(self, x_m: float, y_m: float) -> float:
        return math.hypot(x_m - self.goal_xy[0], y_m - self.goal_xy[1])

    def start(self, x_m: float, y_m: float) -> None:
        """Begin an episode with the robot at (x, y)."""
        self.distance_m = self.goal_distance_m(x_m, y_m)
        self.steps = 0

    def step(self, x_m: float, y_m: float, collided: bool) -> StepOutcome:
        """
        Account for one action that left the robot at (x, y).

        :param x_m: position x after the action (m)
        :param y_m: position y after the action (m)
        :param collided: whether the action touched a wall or an obstacle
        :return: reward and episode end of the action
        """
        previous_distance_m = self.distance_m
        self.distance_m = self.goal_distance_m(x_m, y_m)
        reached = self.distance_m <= self.goal_radius_m
        reward = step_reward(previous_distance_m, self.distance_m, reached, collided,
                             self.reward)
        self.steps += 1
        terminated = reached or collided
        truncated = (not terminated) and self.steps >= self.max_steps
        return StepOutcome(reward=reward, terminated=terminated, truncated=truncated,
                           success=reached, collision=collided and not reached,
                           distance_m=self.distance_m)


@dataclass(frozen=True)
class Observation:
    """One observation as the topic trainer and the bag reader see it."""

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
    """Transitions of consecutive observations, by :class:`Episode`'s rule."""

    def __init__(self, goal_xy: tuple[float, float], goal_radius_m: float,
                 max_steps: int, reward: RewardConfig = _REWARD) -> None:
        self.episode = Episode(goal_xy, goal_radius_m, max_steps, reward)
        self.current: Observation | None = None

    @property
    def steps(self) -> int:
        """Actions taken in the current episode."""
        return self.episode.steps

    def start(self, first: Observation) -> None:
        """Begin an episode at its first observation (the one after the reset)."""
        self.current = first
        self.episode.start(first.pose[0], first.pose[1])

    def step(self, action: np.ndarray, following: Observation) -> Transition:
        """
        Account for one action and the observation it led to.

        :param action: the wheel speeds applied (float32, shape (2,))
        :param following: the next observation
        :return: the transition
        """
        if self.current is None:
            raise RuntimeError('EpisodeTracker.step before start')
        outcome = self.episode.step(following.pose[0], following.pose[1], following.collided)
        transition = Transition(
            obs=self.current.features, action=np.asarray(action, dtype=np.float32),
            reward=outcome.reward, next_obs=following.features,
            terminated=outcome.terminated, truncated=outcome.truncated,
            success=outcome.success, collision=outcome.collision,
            distance_m=outcome.distance_m)
        self.current = following
        return transition

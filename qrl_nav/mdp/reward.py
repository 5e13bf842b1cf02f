# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The step reward (paper eq. 1) and the paper's success thresholds.

Eq. 1 is ambiguous: its second branch pays the distance gained but is labelled "moving
away", and its thresholds t1 only add up if approaching pays the distance gained. The
variants, chosen by :class:`RewardConfig` ``variant``:

- ``'progress'`` (default, the simulator issue's reading): goal -> +10; collision -> -1;
  distance to the goal decreased by at least ``progress_min_m`` -> that decrease;
  otherwise -> ``step_penalty`` (-0.2). A scripted near-optimal driver then lands on t1
  (see ``sim_node.calibrate``) and t1 - 0.2 x (extra steps) = t2.
- ``'paper_literal'``: eq. 1 read literally: distance increased by at least
  ``progress_min_m`` -> the (negative) change ``d_prev - d``; every other step -> -0.2.
  t1 is unreachable this way (a scripted driver scores about 7 / 5 / 3).
- ``'fixed_progress'``: the predecessor's (Hohenfeld et al. 2024) fixed
  ``fixed_progress_reward`` (+0.1) for getting closer by at least 0.1 m; exploitable by
  oscillating, kept for comparison.

Goal takes precedence over collision: touching a wall inside the goal disc still ends the
episode as a success, as the goal check comes first in eq. 1.
"""

from dataclasses import dataclass
import math

from qrl_nav.errors import ConfigError

REWARD_VARIANTS = ('progress', 'paper_literal', 'fixed_progress')

# (t1, t2) per maze, paper section 3.
THRESHOLDS = {'3x3': (12.0, 10.3), '4x4': (13.5, 10.7), '5x5': (14.5, 10.5)}

# The paper's near-optimal step counts, found there by manual testing.
NEAR_OPTIMAL_STEPS = {'3x3': 17, '4x4': 28, '5x5': 40}

# The predecessor paid its fixed reward only for this much progress.
_FIXED_PROGRESS_MIN_M = 0.1


@dataclass(frozen=True)
class RewardConfig:
    """Reward terms of eq. 1 and which reading of its second branch to use."""

    variant: str = 'progress'
    """One of REWARD_VARIANTS (see the module docstring)."""
    goal_reward: float = 10.0
    """Paid when the robot enters the goal disc."""
    collision_reward: float = -1.0
    """Paid when the robot touches a wall or an obstacle."""
    step_penalty: float = -0.2
    """Paid on every other step."""
    progress_min_m: float = 0.05
    """Smallest distance change that counts as moving (closer or away, per variant)."""
    fixed_progress_reward: float = 0.1
    """'fixed_progress' only: paid for getting at least 0.1 m closer."""

    def __post_init__(self) -> None:
        """Validate the variant and the numbers."""
        if self.variant not in REWARD_VARIANTS:
            raise ConfigError(
                f'reward variant {self.variant!r} is unknown; allowed: '
                + ', '.join(repr(name) for name in REWARD_VARIANTS))
        for name in ('goal_reward', 'collision_reward', 'step_penalty', 'progress_min_m',
                     'fixed_progress_reward'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f'reward {name} must be a finite number, got {value!r}')
        if self.progress_min_m < 0.0:
            raise ConfigError(
                f'reward progress_min_m must be >= 0, got {self.progress_min_m!r}')


def step_reward(previous_distance_m: float, distance_m: float, reached_goal: bool,
                collided: bool, config: RewardConfig = RewardConfig()) -> float:
    """
    Reward of one step.

    :param previous_distance_m: distance robot-goal before the action (m)
    :param distance_m: distance robot-goal after the action (m)
    :param reached_goal: the robot ended inside the goal disc
    :param collided: the robot touched a wall or an obstacle during the action
    :param config: reward terms and variant
    :return: the reward
    """
    if reached_goal:
        return float(config.goal_reward)
    if collided:
        return float(config.collision_reward)
    gained_m = previous_distance_m - distance_m
    if config.variant == 'progress':
        if gained_m >= config.progress_min_m:
            return float(gained_m)
    elif config.variant == 'paper_literal':
        if -gained_m >= config.progress_min_m:
            return float(gained_m)
    elif gained_m >= _FIXED_PROGRESS_MIN_M:  # 'fixed_progress'
        return float(config.fixed_progress_reward)
    return float(config.step_penalty)

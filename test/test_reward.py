# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Reward variants of eq. 1 and the paper's thresholds."""

import pytest

from qrl_nav.errors import ConfigError
from qrl_nav.mdp.reward import NEAR_OPTIMAL_STEPS, THRESHOLDS, RewardConfig, step_reward

PROGRESS = RewardConfig()
LITERAL = RewardConfig(variant='paper_literal')
FIXED = RewardConfig(variant='fixed_progress')


def test_goal_and_collision_take_precedence():
    for config in (PROGRESS, LITERAL, FIXED):
        assert step_reward(1.0, 0.5, True, False, config) == 10.0
        assert step_reward(1.0, 0.5, False, True, config) == -1.0
        # Reaching the goal while grazing a wall still counts as the goal.
        assert step_reward(1.0, 0.5, True, True, config) == 10.0


def test_progress_variant_pays_the_decrease():
    assert step_reward(2.0, 1.82, False, False) == pytest.approx(0.18)
    assert step_reward(2.0, 1.95, False, False) == pytest.approx(0.05)  # at the threshold
    assert step_reward(2.0, 1.96, False, False) == -0.2  # too little progress
    assert step_reward(2.0, 2.3, False, False) == -0.2  # moving away
    exact = RewardConfig(progress_min_m=0.25)  # binary fractions: a gain of exactly 0.25
    assert step_reward(1.0, 0.75, False, False, exact) == 0.25


def test_paper_literal_variant_grades_moving_away():
    assert step_reward(2.0, 2.3, False, False, LITERAL) == pytest.approx(-0.3)
    assert step_reward(2.0, 1.8, False, False, LITERAL) == -0.2
    assert step_reward(2.0, 2.01, False, False, LITERAL) == -0.2
    exact = RewardConfig(variant='paper_literal', progress_min_m=0.25)
    assert step_reward(0.75, 1.0, False, False, exact) == -0.25  # exactly at the threshold


def test_fixed_progress_variant():
    assert step_reward(2.0, 1.85, False, False, FIXED) == pytest.approx(0.1)
    assert step_reward(2.0, 1.5, False, False, FIXED) == pytest.approx(0.1)
    assert step_reward(2.0, 1.95, False, False, FIXED) == -0.2
    assert step_reward(0.1, 0.0, False, False, FIXED) == 0.1  # exactly 0.1 m closer


def test_custom_terms():
    config = RewardConfig(goal_reward=5.0, step_penalty=-0.1, progress_min_m=0.2)
    assert step_reward(1.0, 0.9, False, False, config) == -0.1
    assert step_reward(1.0, 0.7, False, False, config) == pytest.approx(0.3)
    assert step_reward(1.0, 0.7, True, False, config) == 5.0


def test_bad_variant_names_the_allowed_ones():
    with pytest.raises(ConfigError, match="'progress', 'paper_literal', 'fixed_progress'"):
        RewardConfig(variant='literal')
    with pytest.raises(ConfigError, match='step_penalty'):
        RewardConfig(step_penalty=float('nan'))
    with pytest.raises(ConfigError, match=r'^reward progress_min_m must be >= 0, got -0\.1$'):
        RewardConfig(progress_min_m=-0.1)
    assert step_reward(1.0, 1.0, False, False, RewardConfig(progress_min_m=0.0)) == 0.0


def test_thresholds_consistent_with_paper():
    # t2 = t1 - 0.2 x (the 50 % extra steps), as the paper defines it (to its rounding).
    for maze, (t1, t2) in THRESHOLDS.items():
        extra_steps = round(1.5 * NEAR_OPTIMAL_STEPS[maze]) - NEAR_OPTIMAL_STEPS[maze]
        assert t1 - 0.2 * extra_steps == pytest.approx(t2, abs=0.25)

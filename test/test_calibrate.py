# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Calibration: the scripted driver reproduces the paper's step counts and t1."""

import json
import math

import numpy as np
import pytest

from qrl_nav.mdp.kinematics import DiffDrive
from qrl_nav.mdp.reward import NEAR_OPTIMAL_STEPS, THRESHOLDS
from qrl_nav.render import plot_trajectory
from sim_node.calibrate import add_commands, calibrate, plan_path, pursuit_action
from sim_node.mazes import load_maze


@pytest.fixture(scope='module')
def results():
    return {(name, dt): calibrate(name, physics_dt_s=dt) for name in ('3x3', '4x4', '5x5')
            for dt in (0.01, 0.02)}


@pytest.mark.parametrize('physics_dt_s', [0.01, 0.02])  # the default and the fast step
@pytest.mark.parametrize('maze', ['3x3', '4x4', '5x5'])
def test_calibration_meets_acceptance(results, maze, physics_dt_s):
    result = results[maze, physics_dt_s]
    assert result['success'] and not result['collision']
    paper_steps = NEAR_OPTIMAL_STEPS[maze]
    assert abs(result['steps'] - paper_steps) <= 0.25 * paper_steps
    assert abs(result['return'] - THRESHOLDS[maze][0]) <= 1.0
    assert result['accepted'] is True
    # The driven path ends in the goal disc and never enters an obstacle's footprint.
    grid_maze = load_maze(maze)
    end_x, end_y = result['path'][-1]
    assert math.hypot(end_x - grid_maze.goal_xy[0], end_y - grid_maze.goal_xy[1]) <= 0.4
    assert min(grid_maze.clearance_m(x, y) for x, y in result['path']) > 0.176
    assert len(result['path']) == result['steps'] + 1


def test_plan_keeps_clearance():
    maze = load_maze('4x4')
    path = plan_path(maze, 0.22)
    assert path[0] == maze.start_xy and path[-1] == maze.goal_xy
    for (ax, ay), (bx, by) in zip(path, path[1:]):
        for t in np.linspace(0, 1, 50):
            assert maze.clearance_m(ax + t * (bx - ax), ay + t * (by - ay)) >= 0.22 - 0.03


def test_pursuit_action_stays_in_bounds_and_turns_the_right_way():
    drive = DiffDrive()
    for angle in np.linspace(-3.0, 3.0, 17):  # straight behind (pi) is either way
        left, right = pursuit_action((0.0, 0.0, 0.0), (math.cos(angle), math.sin(angle)), drive)
        assert 0.0 <= left <= 10.0 and 0.0 <= right <= 10.0
        assert max(left, right) == 10.0
        if angle > 0.05:
            assert right > left  # target on the left: turn counter-clockwise
        elif angle < -0.05:
            assert left > right
    assert pursuit_action((0.0, 0.0, 0.0), (1.0, 0.0), drive) == (10.0, 10.0)


def run_cli(argv):
    import argparse

    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_json_and_plot(tmp_path, capsys):
    out_png = tmp_path / 'cal.png'
    assert run_cli(['calibrate', '--maze', '3x3', '--json', '--plot', str(out_png)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == {'maze', 'success', 'steps', 'return'}
    assert printed['maze'] == '3x3' and printed['success'] is True
    assert out_png.stat().st_size > 10_000


def test_plot_trajectory_generic(tmp_path):
    out_png = plot_trajectory('5x5', [(0.5, 0.5), (1.0, 0.6)], tmp_path / 'sub' / 'p.png',
                              title='two points')
    assert out_png.exists() and out_png.read_bytes()[:4] == b'\x89PNG'

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
PyBullet maze simulator for qrl_nav: world, Gymnasium environment and ROS node.

Importing it registers the Gymnasium ids ``qrl_nav/Maze3x3-v0``, ``Maze4x4-v0``,
``Maze5x5-v0`` (100 actions an episode, the paper's) and ``qrl_nav/Maze-v0`` (``maze=``).
Gymnasium 1.x has no plugin entry points, so a program that has not imported sim_node
names the module in the id, which Gymnasium imports first:
``gymnasium.make('sim_node:qrl_nav/Maze3x3-v0')``.
"""

try:
    import gymnasium
except ImportError:  # the ROS node can run without Gymnasium installed
    gymnasium = None

MAZE_ENV_IDS = {'qrl_nav/Maze3x3-v0': '3x3', 'qrl_nav/Maze4x4-v0': '4x4',
                'qrl_nav/Maze5x5-v0': '5x5'}
MAX_EPISODE_STEPS = 100
"""Actions an episode (the paper's), the environment's own truncation too."""


def _register() -> None:
    # By entry-point string: sim_node.env (and pybullet) load only on gymnasium.make.
    for env_id, maze in MAZE_ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point='sim_node.env:MazeEnv',
                               kwargs={'maze': maze}, max_episode_steps=MAX_EPISODE_STEPS)
    if 'qrl_nav/Maze-v0' not in gymnasium.registry:
        gymnasium.register(id='qrl_nav/Maze-v0', entry_point='sim_node.env:MazeEnv')


if gymnasium is not None:
    _register()

# SPDX-License-Identifier: Apache-2.0
"""PyBullet maze simulator for qrl_nav: world, Gymnasium environment and ROS node."""

try:
    import gymnasium
except ImportError:  # the ROS node can run without Gymnasium installed
    gymnasium = None

MAZE_ENV_IDS = {'qrl_nav/Maze3x3-v0': '3x3', 'qrl_nav/Maze4x4-v0': '4x4',
                'qrl_nav/Maze5x5-v0': '5x5'}


def _register() -> None:
    # By entry-point string: sim_node.env (and pybullet) load only on gymnasium.make.
    for env_id, maze in MAZE_ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point='sim_node.env:MazeEnv',
                               kwargs={'maze': maze})
    if 'qrl_nav/Maze-v0' not in gymnasium.registry:
        gymnasium.register(id='qrl_nav/Maze-v0', entry_point='sim_node.env:MazeEnv')


if gymnasium is not None:
    _register()

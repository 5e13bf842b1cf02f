# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""In-process environment speed: ``MazeEnv`` steps per second with random actions."""

import time

from sim_node.env import MazeEnv
from sim_node.world import PHYSICS_DT_S

FAST_PHYSICS_DT_S = 0.02
"""The opt-in physics step that halves the physics' cost (README, "Speed")."""


def bench_env_steps(maze: str = '3x3', steps: int = 2000, seed: int = 0,
                    drive_model: str = 'physics', physics_dt_s: float = PHYSICS_DT_S) -> dict:
    """
    Measure in-process environment steps per second with random actions and resets.

    :param maze: maze name or path
    :param steps: number of environment steps to time
    :param seed: seed of the action sampler and the environment
    :param drive_model: ``'physics'`` or ``'kinematic'`` (see :mod:`sim_node.world`)
    :param physics_dt_s: Bullet's time step
    :return: ``{'maze', 'drive_model', 'steps', 'episodes', 'seconds', 'steps_per_s',
        'cpu_seconds', 'steps_per_cpu_s', 'physics_steps_per_action', 'physics_dt_s'}``
    """
    env = MazeEnv(maze, drive_model=drive_model, physics_dt_s=physics_dt_s)
    try:
        env.action_space.seed(seed)
        env.reset(seed=seed)
        episodes = 1
        start_s, start_cpu_s = time.perf_counter(), time.process_time()
        for _ in range(int(steps)):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
                episodes += 1
        seconds = time.perf_counter() - start_s
        cpu_seconds = time.process_time() - start_cpu_s
    finally:
        env.close()
    return {'maze': env.maze.name, 'drive_model': drive_model, 'steps': int(steps),
            'episodes': episodes, 'seconds': seconds, 'steps_per_s': int(steps) / seconds,
            # CPU time of this process: the rate on an idle core even when others share it.
            'cpu_seconds': cpu_seconds, 'steps_per_cpu_s': int(steps) / max(cpu_seconds, 1e-9),
            'physics_steps_per_action': env.world.substeps_per_action,
            'physics_dt_s': env.world.physics_dt_s}


def env_steps_per_s(steps: int, maze: str = '3x3') -> dict:
    """
    Return steps per CPU second of both drive models, and of physics at 20 ms, side by side.

    :param steps: steps to time per drive model
    :param maze: maze name
    :return: ``{'physics': ..., 'kinematic': ..., 'physics_dt_0.02': ...}`` (steps per CPU
        second of this process, the rate on an idle core even when other processes share
        the machine; 'physics' at the default 10 ms step)
    """
    runs = {'physics': ('physics', PHYSICS_DT_S), 'kinematic': ('kinematic', PHYSICS_DT_S),
            f'physics_dt_{FAST_PHYSICS_DT_S}': ('physics', FAST_PHYSICS_DT_S)}
    return {name: round(bench_env_steps(maze, steps, 0, drive, dt)['steps_per_cpu_s'], 1)
            for name, (drive, dt) in runs.items()}

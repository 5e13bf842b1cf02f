# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Run a policy over topics: sim_node, agent_node and an episode runner as real processes.

The episode runner is `trainer_node` with `learn: false`: in lockstep it forwards
agent_node's command for each observation, resets the robot with `/initialpose` when an
episode ends (goal, collision or 100 steps), records every topic to a rosbag2 MCAP bag
and writes `summary.json`. The three processes talk over the transport the machine has
(rclpy under ROS 2, else Cyclone DDS on the shipped loopback config), each run isolated
by its own Discovery Tag.
"""

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from qrl_nav.errors import QrlNavError


def _start(module: str, params: dict, env: dict, log_dir: Path,
           remaps: tuple[str, ...] = ()) -> subprocess.Popen:
    args = [sys.executable, '-m', module, '--ros-args']
    for name, value in params.items():
        args += ['-p', f'{name}:={value}']
    for remap in remaps:
        args += ['-r', remap]
    name = 'sim_node' if module == 'sim_node.node' else module.rsplit('.', 1)[-1]
    with open(log_dir / f'{name}.log', 'w') as log:
        return subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)  # as ros2 launch does: nodes exit cleanly
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


def split_episodes(xy_path: list, jump_m: float = 0.5) -> list[list]:
    """Cut an odometry path where the robot jumps (a reset), one list per episode."""
    episodes = [[]]
    for point in xy_path:
        last = episodes[-1][-1] if episodes[-1] else None
        if last is not None and math.dist(last, point) > jump_m:
            episodes.append([])
        episodes[-1].append(point)
    return [episode for episode in episodes if episode]


def run_dds_episodes(policy: str, maze: str, episodes: int, out_dir: str | Path,
                     timeout_s: float = 300.0) -> dict:
    """
    Run `episodes` lockstep episodes of a policy over topics; return the runner's summary.

    :param policy: shipped policy name, policy file or run directory (agent_node's policy)
    :param maze: maze name for sim_node and the runner
    :param episodes: episodes to run
    :param out_dir: where the bag (`bag_0/`), logs, summary and trajectory plot go
    :param timeout_s: give up (and stop every process) after this long
    :return: the summary (successes, reward_mean, steps_mean, episodes_detail, bag, plot)
    """
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob('bag_*'):
        import shutil
        shutil.rmtree(stale)
    env = dict(os.environ)
    env.setdefault('QRL_NAV_DDS_TAG', f'qrl_nav_deploy_{os.getpid()}')
    lockstep = {'lockstep': 'true', 'cmd_type': 'twist_stamped'}
    processes = [
        _start('sim_node.node', {'maze': maze, **lockstep}, env, out_dir,
               remaps=('cmd_vel:=/trainer/cmd_vel',)),
        _start('qrl_nav.nodes.agent_node', {'policy': policy, **lockstep}, env, out_dir),
    ]
    runner = _start('qrl_nav.nodes.trainer_node',
                    {'learn': 'false', 'episodes': episodes, 'maze': maze,
                     'output_dir': str(out_dir), 'model': 'c_7_7'}, env, out_dir)
    try:
        deadline = time.monotonic() + timeout_s
        while runner.poll() is None and time.monotonic() < deadline:
            if any(p.poll() not in (None, 0) for p in processes):
                raise QrlNavError(f'a node died; see the logs in {out_dir}')
            time.sleep(0.1)
        if runner.poll() is None:
            raise QrlNavError(f'episodes did not finish within {timeout_s:.0f} s; see the '
                              f'logs in {out_dir}')
        if runner.returncode != 0:
            raise QrlNavError(f'trainer_node exited with {runner.returncode}; see '
                              f'{out_dir}/trainer_node.log')
    finally:
        for process in (runner, *processes):
            _stop(process)
    summary = json.loads((out_dir / 'summary.json').read_text())
    bag = out_dir / 'bag_0'
    summary['bag'] = str(bag)
    from qrl_nav.bag import odom_path
    from qrl_nav.render import plot_trajectory
    summary['plot'] = str(plot_trajectory(
        maze, split_episodes(odom_path(bag)), out_dir / 'dds_trajectory.png',
        title=f'{policy} over DDS: {summary["successes"]}/{summary["episodes"]}'))
    return summary


def run_deploy(args) -> int:
    summary = run_dds_episodes(args.policy, args.maze, args.episodes, args.out,
                               timeout_s=args.timeout)
    summary.pop('episodes_detail', None)
    print(json.dumps(summary))
    return 0 if summary['episodes'] == args.episodes else 1


def add_commands(subparsers) -> None:
    deploy = subparsers.add_parser(
        'deploy', help='run a policy over topics: sim_node + agent_node processes, lockstep')
    deploy.add_argument('--policy', required=True, help='shipped name, policy file or run dir')
    deploy.add_argument('--maze', default='3x3')
    deploy.add_argument('--episodes', type=int, default=3)
    deploy.add_argument('--out', default='runs/deploy', help='bag, logs, summary, plot')
    deploy.add_argument('--timeout', type=float, default=300.0, help='seconds')
    deploy.set_defaults(func=run_deploy)

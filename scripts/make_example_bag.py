#!/usr/bin/env python3
# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Record the example bag ``bags/example_3x3``: one scripted episode on the 3x3 maze.

The scripted shortest-path driver of ``sim_node.calibrate`` drives ``MazeEnv``; each
control step is written as a lockstep ``sim_node`` publishes it: ``/clock``, ``/scan``
(full 360-ray LaserScan), ``/odom``, ``/tf``, ``/collision`` (std_msgs/Bool), the
episode's ``/path`` and the ``/cmd_vel`` that caused it, plus ``/initialpose`` at the
reset and, first, sim_node's latched ``/tf_static``, ``/map`` and ``/goal_marker``, so
Foxglove or RViz show the maze, the robot, its scan and its path. Header stamps are sim
time (from 0); log times are a fixed wall-clock base plus sim time, so the file is
reproducible.

Usage: ``.venv/bin/python scripts/make_example_bag.py [--out bags/example_3x3]``
"""

import argparse
import math
from pathlib import Path
import shutil

import numpy as np

from qrl_nav import bag, transport
from qrl_nav.mdp.kinematics import DiffDrive, wheels_to_twist
from qrl_nav.transport import msgs
from sim_node import calibrate
from sim_node.env import MazeEnv
from sim_node.mazes import load_maze
from sim_node.node import Simulator

WALL_BASE_NS = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z
CONTROL_PERIOD_NS = 500_000_000


def quaternion_from_yaw(yaw: float):
    return msgs.Quaternion(z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def header(sim_ns: int, frame_id: str):
    return msgs.Header(stamp=transport.ns_to_time(sim_ns), frame_id=frame_id)


def scan_msg(env: MazeEnv, sim_ns: int):
    world = env.world
    return msgs.LaserScan(
        header=header(sim_ns, 'base_scan'), angle_min=world.scan_angle_min,
        angle_max=world.scan_angle_min + (world.scan_rays - 1) * world.scan_angle_increment,
        angle_increment=world.scan_angle_increment, scan_time=CONTROL_PERIOD_NS / 1e9,
        range_min=0.0, range_max=world.max_range_m, ranges=env.scan().tolist())


def odom_msg(env: MazeEnv, sim_ns: int):
    x, y, yaw = env.world.pose()
    linear_mps, angular_radps = env.world.velocity()
    odom = msgs.Odometry(header=header(sim_ns, 'odom'), child_frame_id='base_link')
    odom.pose.pose.position = msgs.Point(x=x, y=y)
    odom.pose.pose.orientation = quaternion_from_yaw(yaw)
    odom.twist.twist.linear.x = linear_mps
    odom.twist.twist.angular.z = angular_radps
    return odom


def static_messages(maze_name: str) -> dict:
    """Return sim_node's latched messages of a maze: tf_static, map, goal_marker."""
    sim = Simulator(maze_name, 360, 5.0, 0.5, DiffDrive(), lockstep=True)
    try:
        return sim.static_messages()
    finally:
        sim.close()


def record_episode(out: Path, maze_name: str = '3x3') -> dict:
    """Drive one scripted episode and write it as a bag; return the bag's info."""
    maze = load_maze(maze_name)
    drive = DiffDrive()
    plan = calibrate.plan_path(maze, drive.base_radius_m + calibrate.PLAN_MARGIN_M)
    env = MazeEnv(maze, max_steps=100)
    sim_ns = 0
    try:
        with bag.BagWriter(out, custom_data={'qrl_nav.maze': maze_name}) as writer:
            writer.add_topic('/initialpose', msgs.PoseWithCovarianceStamped)
            writer.add_topic('/clock', msgs.Clock)
            writer.add_topic('/scan', msgs.LaserScan, 'sensor')
            writer.add_topic('/odom', msgs.Odometry)
            writer.add_topic('/collision', msgs.Bool)
            writer.add_topic('/cmd_vel', msgs.Twist)
            writer.add_topic('/tf', msgs.TFMessage)
            writer.add_topic('/path', msgs.Path)
            for topic, msg in static_messages(maze_name).items():
                writer.add_topic('/' + topic, type(msg), 'latched')
                writer.write('/' + topic, msg, WALL_BASE_NS)
            path = msgs.Path(header=header(0, 'odom'))
            _, info = env.reset(seed=0)
            start = msgs.PoseWithCovarianceStamped(header=header(0, 'map'))
            start.pose.pose.position = msgs.Point(x=info['pose'][0], y=info['pose'][1])
            start.pose.pose.orientation = quaternion_from_yaw(info['pose'][2])
            writer.write('/initialpose', start, WALL_BASE_NS)

            def write_observation(collision: bool) -> None:
                log_ns = WALL_BASE_NS + sim_ns + 1_000_000  # the sim answers 1 ms later
                writer.write('/clock', msgs.Clock(clock=transport.ns_to_time(sim_ns)), log_ns)
                writer.write('/scan', scan_msg(env, sim_ns), log_ns)
                odom = odom_msg(env, sim_ns)
                writer.write('/odom', odom, log_ns)
                transform = msgs.TransformStamped(header=odom.header, child_frame_id='base_link')
                transform.transform.translation = msgs.Vector3(x=odom.pose.pose.position.x,
                                                               y=odom.pose.pose.position.y)
                transform.transform.rotation = odom.pose.pose.orientation
                writer.write('/tf', msgs.TFMessage(transforms=[transform]), log_ns)
                writer.write('/collision', msgs.Bool(data=collision), log_ns)
                path.header = odom.header
                path.poses.append(msgs.PoseStamped(header=odom.header, pose=odom.pose.pose))
                writer.write('/path', path, log_ns)

            write_observation(False)
            while True:
                pose = info['pose']
                # calibrate's follower; its lookahead helper is module-private.
                target = calibrate._lookahead_point(plan, pose[:2], calibrate.LOOKAHEAD_M)
                action = calibrate.pursuit_action(pose, target, drive)
                linear, angular = wheels_to_twist(*action, drive.wheel_radius_m,
                                                  drive.wheel_separation_m)
                writer.write('/cmd_vel', msgs.Twist(linear=msgs.Vector3(x=linear),
                                                    angular=msgs.Vector3(z=angular)),
                             WALL_BASE_NS + sim_ns + 2_000_000)
                _, _, terminated, truncated, info = env.step(np.array(action, np.float32))
                sim_ns += CONTROL_PERIOD_NS
                write_observation(bool(info['collision']))
                if terminated or truncated:
                    break
    finally:
        env.close()
    result = bag.BagReader(out).info()
    result.update(success=bool(info['success']), steps=info['steps'])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default='bags/example_3x3', help='bag directory to write')
    parser.add_argument('--maze', default='3x3', help='maze name (default 3x3)')
    args = parser.parse_args()
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    transport.backend_module('dds')  # serialization only: no participant is created
    result = record_episode(out, args.maze)
    print(f'wrote {out}: {result["message_count"]} messages, {result["size_bytes"]} bytes, '
          f'{result["steps"]} steps, success {result["success"]}')


if __name__ == '__main__':
    main()

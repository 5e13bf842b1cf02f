# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
A second robot that is not sim_node, for agent_node to drive: small and plain on purpose.

A unicycle with TurtleBot3 Burger limits (0.22 m/s, 2.84 rad/s) and a 0.105 m footprint in
a maze's geometry (``sim_node.mazes``), its own ray-cast LiDAR (360 rays over 0..2 pi,
range_max 3.5 m, beyond it inf) at 5 Hz, best-effort odometry at 20 Hz, TwistStamped
commands on cmd_vel (as Jazzy's turtlebot3_node takes them). It integrates in wall time at
50 Hz, and prints one JSON line when it reaches the goal, collides or times out.

Usage: ``python test/second_robot.py MAZE TIMEOUT_S``.
"""

import json
import math
import sys
import time

from qrl_nav import transport
from qrl_nav.transport import msgs
from sim_node.mazes import load_maze

MAX_LINEAR_MPS, MAX_ANGULAR_RADPS, RADIUS_M = 0.22, 2.84, 0.105
RAYS, RANGE_MAX_M, RANGE_MIN_M = 360, 3.5, 0.12
DT_S, SCAN_EVERY, ODOM_EVERY = 0.02, 10, 2  # 50 Hz physics, 5 Hz scans, 25 Hz odometry


def ray_box(x, y, dx, dy, center, half):
    """Distance along (dx, dy) from (x, y) to an axis-aligned box, inf if it misses."""
    near, far = -math.inf, math.inf
    for origin, direction, low, high in ((x, dx, center[0] - half[0], center[0] + half[0]),
                                         (y, dy, center[1] - half[1], center[1] + half[1])):
        if abs(direction) < 1e-12:
            if not low <= origin <= high:
                return math.inf
            continue
        t1, t2 = (low - origin) / direction, (high - origin) / direction
        near, far = max(near, min(t1, t2)), min(far, max(t1, t2))
    return near if near <= far and near >= 0 else math.inf


def ray_circle(x, y, dx, dy, center, radius):
    fx, fy = x - center[0], y - center[1]
    b = fx * dx + fy * dy
    disc = b * b - (fx * fx + fy * fy - radius * radius)
    if disc < 0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t >= 0 else math.inf


def ray_walls(x, y, dx, dy, size):
    """Distance to the inside of the square [0, size]^2 (the outer walls)."""
    ts = [(0 - x) / dx if dx < 0 else (size - x) / dx if dx > 0 else math.inf,
          (0 - y) / dy if dy < 0 else (size - y) / dy if dy > 0 else math.inf]
    return min(ts)


def cast(maze, x, y, angle):
    dx, dy = math.cos(angle), math.sin(angle)
    hits = [ray_walls(x, y, dx, dy, maze.size)]
    hits += [ray_box(x, y, dx, dy, box.center_xy, box.half_extents_xy) for box in maze.boxes]
    hits += [ray_circle(x, y, dx, dy, c.center_xy, c.radius_m) for c in maze.cylinders]
    distance = min(hits)
    return distance if distance <= RANGE_MAX_M else math.inf


def collides(maze, x, y):
    return maze.clearance_m(x, y) < RADIUS_M


def main() -> int:
    maze, timeout_s = load_maze(sys.argv[1]), float(sys.argv[2])
    x, y = maze.start_xy
    yaw, command = maze.start_yaw, (0.0, 0.0)
    transport.init([])
    node = transport.Node('second_robot')
    scan_pub = node.create_publisher(msgs.LaserScan, 'scan', transport.SENSOR_QOS)
    odom_pub = node.create_publisher(msgs.Odometry, 'odom', transport.SENSOR_QOS)  # best effort

    def on_command(msg) -> None:
        nonlocal command
        command = (msg.twist.linear.x, msg.twist.angular.z)

    node.create_subscription(msgs.TwistStamped, 'cmd_vel', on_command, transport.RELIABLE_QOS)
    started, tick, outcome, commands = time.monotonic(), 0, 'timeout', 0
    while time.monotonic() - started < timeout_s:
        linear = max(-MAX_LINEAR_MPS, min(MAX_LINEAR_MPS, command[0]))
        angular = max(-MAX_ANGULAR_RADPS, min(MAX_ANGULAR_RADPS, command[1]))
        commands += command != (0.0, 0.0)
        x += linear * math.cos(yaw) * DT_S
        y += linear * math.sin(yaw) * DT_S
        yaw = math.atan2(math.sin(yaw + angular * DT_S), math.cos(yaw + angular * DT_S))
        if collides(maze, x, y):
            outcome = 'collision'
            break
        if math.hypot(x - maze.goal_xy[0], y - maze.goal_xy[1]) < maze.goal_radius_m:
            outcome = 'goal'
            break
        if tick % SCAN_EVERY == 0:
            increment = 2 * math.pi / RAYS
            scan = msgs.LaserScan(angle_min=0.0, angle_increment=increment,
                                  angle_max=(RAYS - 1) * increment, range_min=RANGE_MIN_M,
                                  range_max=RANGE_MAX_M,
                                  ranges=[cast(maze, x, y, yaw + i * increment)
                                          for i in range(RAYS)])
            scan.header.frame_id = 'base_scan'
            scan_pub.publish(scan)
        if tick % ODOM_EVERY == 0:
            odom = msgs.Odometry()
            odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
            odom.pose.pose.orientation.z = math.sin(yaw / 2)
            odom.pose.pose.orientation.w = math.cos(yaw / 2)
            odom.twist.twist.linear.x, odom.twist.twist.angular.z = linear, angular
            odom_pub.publish(odom)
        tick += 1
        transport.spin_once(node, 0.0)
        time.sleep(max(0.0, started + tick * DT_S - time.monotonic()))
    print(json.dumps({'outcome': outcome, 'xy': [x, y], 'seconds': time.monotonic() - started,
                      'moving_ticks': commands}), flush=True)
    node.destroy_node()
    transport.try_shutdown()
    return 0 if outcome == 'goal' else 1


if __name__ == '__main__':
    raise SystemExit(main())

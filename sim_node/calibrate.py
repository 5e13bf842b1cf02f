# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Calibration: a scripted near-optimal driver through :class:`~sim_node.env.MazeEnv`.

The driver plans the shortest collision-free path for the robot's footprint (a grid of
``PLAN_RESOLUTION_M`` cells whose centres keep ``base_radius_m + PLAN_MARGIN_M`` from
every wall and obstacle, Dijkstra with 8 neighbours, then string-pulled to the fewest
straight segments with line of sight), and follows it with a pure-pursuit controller
whose wheel speeds stay within the action bounds: one wheel at the maximum, the other
slowed by the amount that turns the heading onto the look-ahead point within one
0.5 s action. Its steps and return are compared with the paper's near-optimal step
counts and threshold t1 (acceptance: success, steps within 25 %, return within 1.0).
"""

import argparse
import heapq
import json
import math
from pathlib import Path

import numpy as np

from qrl_nav.errors import ConfigError
from qrl_nav.mdp.features import wrap_angle
from qrl_nav.mdp.kinematics import ACTION_PERIOD_S, DiffDrive, physics_steps
from qrl_nav.mdp.reward import NEAR_OPTIMAL_STEPS, THRESHOLDS
from sim_node.mazes import Maze, known_mazes, load_maze
from sim_node.world import PHYSICS_DT_S

PLAN_RESOLUTION_M = 0.02
# Extra clearance beyond the base radius: the follower cuts corners by a few cm.
PLAN_MARGIN_M = 0.04
LOOKAHEAD_M = 0.35
STEP_TOLERANCE = 0.25
RETURN_TOLERANCE = 1.0
_DEFAULT_DRIVE = DiffDrive()


# -- planning -------------------------------------------------------------------------

def _clearance_grid(maze: Maze, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each cell centre to the nearest wall or obstacle; cell centres."""
    n_cells = int(round(maze.size / resolution_m))
    centres_m = (np.arange(n_cells) + 0.5) * resolution_m
    xs, ys = np.meshgrid(centres_m, centres_m, indexing='ij')  # (ix, iy)
    clearance = np.minimum.reduce([xs, ys, maze.size - xs, maze.size - ys])
    for box in maze.boxes:
        dx = np.maximum(np.abs(xs - box.center_xy[0]) - box.half_extents_xy[0], 0.0)
        dy = np.maximum(np.abs(ys - box.center_xy[1]) - box.half_extents_xy[1], 0.0)
        clearance = np.minimum(clearance, np.hypot(dx, dy))
    for cylinder in maze.cylinders:
        distance = np.hypot(xs - cylinder.center_xy[0], ys - cylinder.center_xy[1])
        clearance = np.minimum(clearance, np.maximum(distance - cylinder.radius_m, 0.0))
    return clearance, centres_m


def plan_path(maze: Maze, clearance_m: float, resolution_m: float = PLAN_RESOLUTION_M
              ) -> list[tuple[float, float]]:
    """
    Shortest path from the start to the goal centre keeping ``clearance_m`` from obstacles.

    :param maze: the maze
    :param clearance_m: required distance from the robot's centre to any obstacle (m)
    :param resolution_m: grid cell size (m)
    :return: waypoints [(x, y), ...] from the start to the goal centre, string-pulled
    :raises ConfigError: if no path exists with that clearance
    """
    clearance, centres_m = _clearance_grid(maze, resolution_m)
    free = clearance >= clearance_m
    n_cells = free.shape[0]

    def cell_of(xy):
        return tuple(int(min(max(v // resolution_m, 0), n_cells - 1)) for v in xy)

    start, goal = cell_of(maze.start_xy), cell_of(maze.goal_xy)
    if not free[start] or not free[goal]:
        raise ConfigError(f'maze {maze.name}: start or goal has less than {clearance_m} m '
                          'clearance for the planner')
    neighbours = [(dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                  if dx or dy]
    cost = {start: 0.0}
    parent = {start: None}
    queue = [(0.0, start)]
    while queue:
        cost_here, cell = heapq.heappop(queue)
        if cell == goal:
            break
        if cost_here > cost[cell]:
            continue
        for dx, dy, length in neighbours:
            nxt = (cell[0] + dx, cell[1] + dy)
            if not (0 <= nxt[0] < n_cells and 0 <= nxt[1] < n_cells) or not free[nxt]:
                continue
            new_cost = cost_here + length
            if new_cost < cost.get(nxt, math.inf):
                cost[nxt], parent[nxt] = new_cost, cell
                heapq.heappush(queue, (new_cost, nxt))
    if goal not in parent:
        raise ConfigError(f'maze {maze.name}: no path from start to goal with {clearance_m} m '
                          'clearance')
    cells = []
    cell = goal
    while cell is not None:
        cells.append(cell)
        cell = parent[cell]
    cells.reverse()
    points = [maze.start_xy] + [(centres_m[i], centres_m[j]) for i, j in cells[1:-1]] \
        + [maze.goal_xy]

    def visible(a, b):
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        for t in np.linspace(0.0, 1.0, max(int(length / (resolution_m / 2)), 2)):
            if not free[cell_of((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))]:
                return False
        return True

    # String pulling: from each waypoint jump to the farthest point still in sight.
    waypoints = [points[0]]
    index = 0
    while index < len(points) - 1:
        farthest = index + 1
        for candidate in range(len(points) - 1, index, -1):
            if visible(points[index], points[candidate]):
                farthest = candidate
                break
        waypoints.append(points[farthest])
        index = farthest
    return [(float(x), float(y)) for x, y in waypoints]


# -- following ------------------------------------------------------------------------

def _lookahead_point(path: list, xy: tuple, lookahead_m: float) -> tuple[float, float]:
    """Point ``lookahead_m`` along the path beyond the robot's projection onto it."""
    best = (math.inf, 0, 0.0)
    for index in range(len(path) - 1):
        (ax, ay), (bx, by) = path[index], path[index + 1]
        seg_x, seg_y = bx - ax, by - ay
        seg_len_sq = seg_x * seg_x + seg_y * seg_y
        t = 0.0 if seg_len_sq == 0 else min(max(
            ((xy[0] - ax) * seg_x + (xy[1] - ay) * seg_y) / seg_len_sq, 0.0), 1.0)
        distance = math.hypot(ax + t * seg_x - xy[0], ay + t * seg_y - xy[1])
        if distance < best[0]:
            best = (distance, index, t)
    _, index, t = best
    remaining_m = lookahead_m
    ax, ay = path[index]
    bx, by = path[index + 1]
    px, py = ax + t * (bx - ax), ay + t * (by - ay)
    while True:
        left_m = math.hypot(bx - px, by - py)
        if remaining_m <= left_m or index + 1 == len(path) - 1:
            scale = min(remaining_m / left_m, 1.0) if left_m > 0 else 0.0
            return px + scale * (bx - px), py + scale * (by - py)
        remaining_m -= left_m
        index += 1
        px, py = bx, by
        bx, by = path[index + 1]


def pursuit_action(pose: tuple, target_xy: tuple, drive: DiffDrive = _DEFAULT_DRIVE,
                   action_period_s: float = 0.5) -> tuple[float, float]:
    """
    Wheel speeds that head for ``target_xy`` as fast as the bounds allow.

    The faster wheel runs at the maximum; the other is slowed by the difference that
    turns the heading error away within one action period (dead-beat), limited to the
    bounds (so the tightest turn is one wheel stopped).

    :param pose: (x, y, yaw) of the robot
    :param target_xy: point to head for
    :param drive: wheel geometry and bounds
    :param action_period_s: how long the action is held (s)
    :return: (left_radps, right_radps)
    """
    x, y, yaw = pose
    error_rad = wrap_angle(math.atan2(target_xy[1] - y, target_xy[0] - x) - yaw)
    # omega = error / period; wheel difference = omega L / r.
    difference = error_rad / action_period_s * drive.wheel_separation_m / drive.wheel_radius_m
    top = drive.wheel_speed_max_radps
    span = top - drive.wheel_speed_min_radps
    difference = min(max(difference, -span), span)
    if difference >= 0.0:
        return top - difference, top
    return top, top + difference


def drive_path(maze: Maze | str, path: list | None = None, *, max_steps: int = 100,
               env=None, drive_model: str = 'physics', physics_dt_s: float = PHYSICS_DT_S) -> dict:
    """
    Drive the planned path through a :class:`~sim_node.env.MazeEnv` and record it.

    :param maze: maze or name
    :param path: waypoints; planned with :func:`plan_path` when None
    :param max_steps: episode step limit
    :param env: an existing MazeEnv of this maze to use (else one is made and closed)
    :param drive_model: the made env's drive model (``'physics'`` or ``'kinematic'``)
    :param physics_dt_s: the made env's physics step (s)
    :return: ``{'maze', 'success', 'collision', 'steps', 'return', 'path', 'plan'}``
        where ``path`` is the driven [(x, y), ...] including the start
    """
    from sim_node.env import MazeEnv  # the env imports this module for rendering

    maze = load_maze(maze)
    drive = DiffDrive()
    if path is None:
        path = plan_path(maze, drive.base_radius_m + PLAN_MARGIN_M)
    own_env = env is None
    env = env if env is not None else MazeEnv(maze, max_steps=max_steps,
                                                drive_model=drive_model,
                                                physics_dt_s=physics_dt_s)
    try:
        _, info = env.reset(seed=0)
        driven = [tuple(info['pose'][:2])]
        total = 0.0
        steps = 0
        while True:
            pose = info['pose']
            action = pursuit_action(pose, _lookahead_point(path, pose[:2], LOOKAHEAD_M), drive)
            _, reward, terminated, truncated, info = env.step(np.array(action, np.float32))
            total += reward
            steps += 1
            driven.append(tuple(info['pose'][:2]))
            if terminated or truncated:
                break
    finally:
        if own_env:
            env.close()
    return {'maze': maze.name, 'success': bool(info['success']),
            'collision': bool(info['collision']), 'steps': steps, 'return': round(total, 4),
            'path': [(round(x, 4), round(y, 4)) for x, y in driven],
            'plan': [(round(x, 4), round(y, 4)) for x, y in path]}


def calibrate(maze: Maze | str, drive_model: str = 'physics',
              physics_dt_s: float = PHYSICS_DT_S) -> dict:
    """
    Run the scripted near-optimal driver on a maze.

    :param maze: maze name, path or Maze
    :param drive_model: ``'physics'`` (default) or ``'kinematic'`` (see sim_node.world)
    :param physics_dt_s: Bullet's time step (s)
    :return: ``{'maze', 'success', 'steps', 'return', 'path', ...}`` plus the paper's
        reference (``paper_steps``, ``t1``, ``t2``) and ``accepted`` where the maze has one
    """
    result = drive_path(maze, drive_model=drive_model, physics_dt_s=physics_dt_s)
    name = result['maze']
    if name in THRESHOLDS:
        t1, t2 = THRESHOLDS[name]
        paper_steps = NEAR_OPTIMAL_STEPS[name]
        result.update(paper_steps=paper_steps, t1=t1, t2=t2, accepted=bool(
            result['success']
            and abs(result['steps'] - paper_steps) <= STEP_TOLERANCE * paper_steps
            and abs(result['return'] - t1) <= RETURN_TOLERANCE))
    return result


# -- command line ---------------------------------------------------------------------

def _markdown_table(results: list[dict]) -> str:
    lines = ['| maze | success | steps | paper NO steps | return | paper t1 | accepted |',
             '|---|---|---|---|---|---|---|']
    for result in results:
        lines.append('| {maze} | {success} | {steps} | {paper} | {ret:.2f} | {t1} | {ok} |'.format(
            maze=result['maze'], success='yes' if result['success'] else 'no',
            steps=result['steps'], paper=result.get('paper_steps', '-'),
            ret=result['return'], t1=result.get('t1', '-'),
            ok={True: 'yes', False: 'NO'}.get(result.get('accepted'), '-')))
    return '\n'.join(lines)


def _run_calibrate(args: argparse.Namespace) -> int:
    try:
        physics_steps(ACTION_PERIOD_S, args.physics_dt_s)
    except ValueError as error:
        raise ConfigError(f'--physics-dt-s: {error}') from None
    names = known_mazes() if args.maze == 'all' else [args.maze]
    results = []
    for name in names:
        result = calibrate(name, args.drive_model, args.physics_dt_s)
        results.append(result)
        out_png = None
        if args.plot and len(names) == 1:
            out_png = args.plot
        elif args.plot_dir:
            out_png = Path(args.plot_dir) / f'calibration_maze_{result["maze"]}.png'
        if out_png:
            from qrl_nav.render import plot_trajectory

            plot_trajectory(name, result['path'], out_png, title=(
                f'maze {result["maze"]}: {result["steps"]} steps, return '
                f'{result["return"]:.2f}' + (' (success)' if result['success'] else '')))
    summaries = [{key: result[key] for key in ('maze', 'success', 'steps', 'return')}
                 for result in results]
    if args.json:
        print(json.dumps(summaries[0] if args.maze != 'all' else summaries))
    else:
        print(_markdown_table(results))
    return 0 if all(result.get('accepted', result['success']) for result in results) else 1


def add_commands(subparsers) -> None:
    """Register ``qrl-nav calibrate`` on the ``qrl-nav`` subparsers."""
    parser = subparsers.add_parser(
        'calibrate', help='drive the scripted near-optimal path; compare with the paper',
        description='Drive a planned shortest path with a wheel-speed follower through the '
                    "environment and compare steps and return with the paper's near-optimal "
                    'step counts and t1. Exit status 1 if a maze misses the acceptance band '
                    '(steps within 25 %, return within 1.0 of t1).')
    parser.add_argument('--maze', default='3x3',
                        help='maze name or YAML path, or "all" (default 3x3)')
    parser.add_argument('--json', action='store_true',
                        help='print JSON ({"maze", "success", "steps", "return"})')
    parser.add_argument('--plot', metavar='FILE.png', help='write the driven path (one maze)')
    parser.add_argument('--plot-dir', metavar='DIR',
                        help='write calibration_maze_<name>.png per maze here')
    parser.add_argument('--drive-model', choices=('physics', 'kinematic'), default='physics',
                        help='robot model of the simulator (default physics)')
    parser.add_argument('--physics-dt-s', type=float, default=PHYSICS_DT_S,
                        help="Bullet's time step in s (default 0.01; 0.02 halves the cost)")
    parser.set_defaults(func=_run_calibrate)

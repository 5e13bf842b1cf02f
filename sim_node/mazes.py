# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Maze layouts as data: ``config/mazes/maze_<name>.yaml``, validated on load.

A maze file (units m and rad, 1 m cells; see ``config/mazes/maze_3x3.yaml``)::

    name: '3x3'                       # optional, default: the file name without maze_
    size: 3                           # arena [0, size] x [0, size]
    start: {xy: [0.5, 0.5], yaw_rad: 0.0}
    goal: {xy: [2.5, 2.5], radius_m: 0.4}
    boxes:                            # centre and half-extents in x, y
      - {center: [0.5, 1.5], half_extents: [0.5, 0.5]}
    cylinders:                        # centre and radius
      - {center: [1.8, 2.0], radius_m: 0.2}

Where names are looked up, first match wins: the directories in ``QRL_NAV_MAZE_PATH``
(``os.pathsep``-separated, for a user's own mazes), the source tree's ``config/mazes``
(editable installs), then the installed share directory ``share/qrl_nav/config/mazes``
(pip's data_files or colcon's install space). A path to a YAML file also works.
"""

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import sys

import yaml

from qrl_nav.errors import ConfigError
from qrl_nav.mdp.kinematics import DiffDrive

MAZE_PATH_ENV = 'QRL_NAV_MAZE_PATH'
WALL_THICKNESS_M = 0.04
WALL_HEIGHT_M = 0.6
OBSTACLE_HALF_HEIGHT_M = 0.3
DEFAULT_GOAL_RADIUS_M = 0.4
MAX_SIZE_M = 100.0
"""The largest arena accepted: the LiDAR, the reward and PyBullet are tuned for metres."""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle (half-height OBSTACLE_HALF_HEIGHT_M)."""

    center_xy: tuple[float, float]
    half_extents_xy: tuple[float, float]
    name: str = 'box'

    def distance_m(self, x: float, y: float) -> float:
        """Distance from a point to the box footprint (0 inside)."""
        dx = max(abs(x - self.center_xy[0]) - self.half_extents_xy[0], 0.0)
        dy = max(abs(y - self.center_xy[1]) - self.half_extents_xy[1], 0.0)
        return math.hypot(dx, dy)


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder obstacle (height WALL_HEIGHT_M)."""

    center_xy: tuple[float, float]
    radius_m: float
    name: str = 'cylinder'

    def distance_m(self, x: float, y: float) -> float:
        """Distance from a point to the cylinder footprint (0 inside)."""
        return max(math.hypot(x - self.center_xy[0], y - self.center_xy[1]) - self.radius_m, 0.0)


@dataclass
class Maze:
    """One maze: arena [0, size]^2 with boundary walls, obstacles, start and goal."""

    name: str
    size: float
    start_xy: tuple[float, float]
    start_yaw: float
    goal_xy: tuple[float, float]
    goal_radius_m: float = DEFAULT_GOAL_RADIUS_M
    boxes: tuple[Box, ...] = field(default_factory=tuple)
    cylinders: tuple[Cylinder, ...] = field(default_factory=tuple)

    @property
    def obstacles(self) -> tuple:
        """Boxes then cylinders."""
        return tuple(self.boxes) + tuple(self.cylinders)

    def clearance_m(self, x: float, y: float) -> float:
        """Distance from a point to the nearest obstacle or arena wall (negative outside)."""
        wall_m = min(x, y, self.size - x, self.size - y)
        return min([wall_m] + [obstacle.distance_m(x, y) for obstacle in self.obstacles])

    def occupancy(self, resolution_m: float = 0.05) -> tuple[list[list[int]], float]:
        """
        Rasterise the maze as nav_msgs/OccupancyGrid does: 100 occupied, 0 free.

        The grid covers ``[-resolution_m, size + resolution_m]`` on both axes, so the
        boundary walls show; a cell is occupied when its centre is in a wall or obstacle.

        :param resolution_m: cell side (m)
        :return: (rows of cells, row j at y and column i at x from the origin; the origin,
            the outer corner of cell (0, 0), at (origin, origin) in the maze frame (m))
        """
        origin_m = -resolution_m
        cells = math.ceil((self.size + 2.0 * resolution_m) / resolution_m - 1e-9)
        centres = [origin_m + (k + 0.5) * resolution_m for k in range(cells)]
        return [[100 if self.clearance_m(x, y) <= 0.0 else 0 for x in centres]
                for y in centres], origin_m


def _source_maze_dir() -> Path:
    return Path(__file__).resolve().parents[1] / 'config' / 'mazes'


def maze_dirs() -> list[Path]:
    """Directories searched for ``maze_<name>.yaml``, in order (see the module docstring)."""
    dirs = [Path(entry) for entry in os.environ.get(MAZE_PATH_ENV, '').split(os.pathsep)
            if entry]
    dirs.append(_source_maze_dir())
    for prefix in dict.fromkeys((sys.prefix, os.environ.get('AMENT_PREFIX_PATH', ''))):
        for root in prefix.split(os.pathsep):
            if root:
                dirs.append(Path(root) / 'share' / 'qrl_nav' / 'config' / 'mazes')
    return [path for path in dict.fromkeys(dirs) if path.is_dir()]


def _short_name(stem: str) -> str:
    return stem[len('maze_'):] if stem.startswith('maze_') else stem


def known_mazes() -> list[str]:
    """Names of the mazes found in :func:`maze_dirs` (e.g. ``['3x3', '4x4', '5x5']``)."""
    names = {_short_name(path.stem) for directory in maze_dirs()
             for path in directory.glob('maze_*.yaml')}
    return sorted(names, key=lambda name: (len(name), name))


def _find_maze_file(name_or_path: str | os.PathLike) -> Path:
    text = os.fspath(name_or_path)
    candidate = Path(text)
    if candidate.suffix in ('.yaml', '.yml'):
        if not candidate.is_file():
            raise ConfigError(f'maze file {text} does not exist')
        return candidate
    short = _short_name(text)
    for directory in maze_dirs():
        path = directory / f'maze_{short}.yaml'
        if path.is_file():
            return path
    raise ConfigError(
        f'unknown maze {text!r}; known mazes: {", ".join(known_mazes()) or "none found"} '
        f'(or give a path to a maze YAML file)')


def _mapping(value, key: str, allowed: tuple, required: tuple) -> dict:
    if not isinstance(value, dict):
        what = f'maze key {key!r}' if key else f'a maze (keys {", ".join(allowed)})'
        raise ConfigError(f'{what} must be a mapping, got {value!r:.80}')
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ConfigError(f'maze key {f"{key}." if key else ""}{unknown[0]} is unknown; '
                          'allowed: ' + ', '.join(allowed))
    for name in required:
        if name not in value:
            raise ConfigError(f'maze is missing key {key}.{name}' if key else
                              f'maze is missing key {name!r}')
    return value


def _number(value, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ConfigError(f'maze key {key} must be a finite number, got {value!r}')
    if positive and value <= 0:
        raise ConfigError(f'maze key {key} must be positive, got {value!r}')
    return float(value)


def _list(value, key: str) -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ConfigError(f'maze key {key} must be a list, got {value!r:.80}')
    return value


def _pair(value, key: str, positive: bool = False) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f'maze key {key} must be a pair [x, y], got {value!r}')
    return (_number(value[0], f'{key}[0]', positive), _number(value[1], f'{key}[1]', positive))


def maze_from_dict(data: dict, default_name: str = 'maze') -> Maze:
    """
    Build and validate a :class:`Maze` from a parsed maze file.

    :param data: the YAML mapping
    :param default_name: name used when the mapping has no ``name``
    :return: the maze
    :raises ConfigError: naming the missing or bad key, or the object the start overlaps
    """
    top = _mapping(data, '', ('name', 'size', 'start', 'goal', 'boxes', 'cylinders'),
                   ('size', 'start', 'goal'))
    name = top.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise ConfigError(f'maze key name must be a non-empty string, got {name!r:.80}')
    size = _number(top['size'], 'size', positive=True)
    if size > MAX_SIZE_M:
        raise ConfigError(f'maze key size must be in (0, {MAX_SIZE_M:g}] m, got {size:g}')
    start = _mapping(top['start'], 'start', ('xy', 'yaw_rad'), ('xy',))
    goal = _mapping(top['goal'], 'goal', ('xy', 'radius_m'), ('xy',))
    boxes = []
    for index, item in enumerate(_list(top.get('boxes'), 'boxes')):
        key = f'boxes[{index}]'
        item = _mapping(item, key, ('center', 'half_extents'), ('center', 'half_extents'))
        boxes.append(Box(_pair(item['center'], f'{key}.center'),
                         _pair(item['half_extents'], f'{key}.half_extents', positive=True),
                         key))
    cylinders = []
    for index, item in enumerate(_list(top.get('cylinders'), 'cylinders')):
        key = f'cylinders[{index}]'
        item = _mapping(item, key, ('center', 'radius_m'), ('center', 'radius_m'))
        cylinders.append(Cylinder(_pair(item['center'], f'{key}.center'),
                                  _number(item['radius_m'], f'{key}.radius_m', positive=True),
                                  key))
    maze = Maze(name=name, size=size,
                start_xy=_pair(start['xy'], 'start.xy'),
                start_yaw=_number(start.get('yaw_rad', 0.0), 'start.yaw_rad'),
                goal_xy=_pair(goal['xy'], 'goal.xy'),
                goal_radius_m=_number(goal.get('radius_m', DEFAULT_GOAL_RADIUS_M),
                                      'goal.radius_m', positive=True),
                boxes=tuple(boxes), cylinders=tuple(cylinders))
    _check_placement(maze)
    return maze


def _check_placement(maze: Maze, base_radius_m: float = DiffDrive().base_radius_m) -> None:
    for obstacle in maze.obstacles:
        x, y = obstacle.center_xy
        if not (0.0 <= x <= maze.size and 0.0 <= y <= maze.size):
            raise ConfigError(f'maze {maze.name}: {obstacle.name}.center {obstacle.center_xy} '
                              f'is outside the arena [0, {maze.size:g}]^2')
    goal_x, goal_y = maze.goal_xy
    if not (0.0 < goal_x < maze.size and 0.0 < goal_y < maze.size):
        raise ConfigError(f'maze {maze.name}: goal.xy {maze.goal_xy} is outside the arena '
                          f'[0, {maze.size:g}]^2')
    start_x, start_y = maze.start_xy
    if not (0.0 < start_x < maze.size and 0.0 < start_y < maze.size):
        raise ConfigError(f'maze {maze.name}: start.xy {maze.start_xy} is outside the arena '
                          f'[0, {maze.size:g}]^2')
    # The robot's whole footprint must be free, or the first step is a collision.
    for obstacle in maze.obstacles:
        if obstacle.distance_m(start_x, start_y) < base_radius_m:
            raise ConfigError(f'maze {maze.name}: start.xy {maze.start_xy} is inside or '
                              f'touching {obstacle.name} (robot radius {base_radius_m} m)')
        if obstacle.distance_m(goal_x, goal_y) <= 0.0:
            raise ConfigError(f'maze {maze.name}: goal.xy {maze.goal_xy} is inside '
                              f'{obstacle.name}')
    if min(start_x, start_y, maze.size - start_x, maze.size - start_y) < base_radius_m:
        raise ConfigError(f'maze {maze.name}: start.xy {maze.start_xy} is closer than the '
                          f'robot radius {base_radius_m} m to a wall')


def load_maze(name_or_path: str | os.PathLike) -> Maze:
    """
    Load and validate a maze by name (``'3x3'`` or ``'maze_3x3'``) or YAML path.

    :param name_or_path: a known maze name or a path to a ``.yaml`` file
    :return: the maze
    :raises ConfigError: unknown name (listing the known ones), unreadable YAML, missing
        or bad key (named), start overlapping an obstacle or goal outside the arena
    """
    if isinstance(name_or_path, Maze):
        return name_or_path
    path = _find_maze_file(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f'maze file {path} cannot be read: {error}') from error
    except yaml.YAMLError as error:
        raise ConfigError(f'maze file {path} is not valid YAML: {error}') from error
    if data is None:
        raise ConfigError(f'maze file {path} is empty')
    try:
        return maze_from_dict(data, default_name=_short_name(path.stem))
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from None

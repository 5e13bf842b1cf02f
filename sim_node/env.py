# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The paper's maze navigation MDP as a Gymnasium environment over :class:`World`."""

import math

import gymnasium
from gymnasium import spaces
import numpy as np

from qrl_nav.mdp.episode import Episode
from qrl_nav.mdp.features import FeatureConfig, observation, scan_indices
from qrl_nav.mdp.kinematics import DiffDrive
from qrl_nav.mdp.reward import RewardConfig
from sim_node.mazes import Maze, load_maze
from sim_node.world import PHYSICS_DT_S, World

_DEFAULT_REWARD = RewardConfig()
_DEFAULT_DRIVE = DiffDrive()


class MazeEnv(gymnasium.Env):
    """
    A TurtleBot 2 drives from the start cell to the goal disc of a maze (paper section 3).

    ## Action space

    ``Box(0, 10, (2,), float32)``: wheel angular speeds, each held for one control period
    of 0.5 s (50 physics steps of 10 ms). Out-of-range values are clipped (Gymnasium's
    Box convention); NaN raises ``ValueError``.

    | index | action | min | max | unit |
    |---|---|---|---|---|
    | 0 | left wheel speed | 0 | 10 | rad/s |
    | 1 | right wheel speed | 0 | 10 | rad/s |

    ## Observation space

    ``Box((6,), float32)``, computed by :func:`qrl_nav.mdp.features.observation` from the
    LaserScan-layout ranges, the yaw and the body-frame velocity, exactly as the ROS nodes
    compute it from ``/scan`` and ``/odom``:

    | index | feature | min | max | normalisation |
    |---|---|---|---|---|
    | 0 | LiDAR at -pi/4 (right front) | 0 | 1 | range / max_range_m, clipped; no hit -> 1 |
    | 1 | LiDAR at 0 (ahead) | 0 | 1 | as above |
    | 2 | LiDAR at +pi/4 (left front) | 0 | 1 | as above |
    | 3 | yaw | -pi | pi | none (rad, counter-clockwise from +x) |
    | 4 | linear speed | 0 | 1 | v / (r w_max) |
    | 5 | angular speed | 0 | 1 | (omega + omega_max) / (2 omega_max), omega_max = 2 r w_max / L |

    Only the three feature rays of the ``scan_rays`` scan are cast per step (the others
    would be thrown away); they are bit-for-bit the values the full scan has there, which
    :meth:`scan` returns on demand (test ``test_obs_equals_full_scan_features``).

    ## Rewards

    Paper eq. 1 as :func:`qrl_nav.mdp.reward.step_reward` reads it (``reward`` argument):
    goal reached -> +10; collision -> -1; distance to the goal decreased by at least
    0.05 m -> that decrease; otherwise -0.2.

    ## Starting state

    The maze's start pose ((0.5, 0.5), yaw 0 in the paper's mazes), at rest, plus a
    uniform offset in [-start_noise_m, start_noise_m] per axis and in
    [-start_noise_yaw_rad, start_noise_yaw_rad] for the yaw, drawn from ``np_random``
    (evaluation uses a small seeded noise so its episodes differ). ``reset(options=
    {'pose': (x, y, yaw)})`` starts from that pose instead (the ROS ``/initialpose``).

    ## Episode end

    Terminated when the robot is within ``goal_radius_m`` (0.4 m) of the goal centre
    (success; checked first) or touched a wall or an obstacle in any 10 ms physics step of
    the action (collision). Truncated after ``max_steps`` (100) actions; truncation is
    not a terminal state for learning.

    ## Arguments

    ``maze`` (name such as ``'3x3'``, ``'maze_4x4'``, a YAML path or a Maze),
    ``scan_rays`` (LiDAR rays over the full circle), ``max_range_m`` (LiDAR range mapping
    to 1.0), ``max_steps``, ``reward`` (:class:`~qrl_nav.mdp.reward.RewardConfig`),
    ``start_noise_m``, ``start_noise_yaw_rad``, ``render_mode`` (None or 'rgb_array'),
    ``drive`` (:class:`~qrl_nav.mdp.kinematics.DiffDrive`), ``drive_model`` (``'physics'``:
    wheels under Bullet velocity control, or ``'kinematic'``: ideal wheels, ~9x faster;
    see :mod:`sim_node.world`), ``physics_dt_s`` (Bullet's step, 0.01 s; 0.02 about halves
    the physics' cost, see the README's "Speed").

    ``info`` holds ``success``, ``collision``, ``distance_m``, ``pose`` (x, y, yaw),
    ``wheel_speeds`` (the clipped action applied) and ``steps``.
    """

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 2}

    def __init__(self, maze: str | Maze = '3x3', *, scan_rays: int = 360,
                 max_range_m: float = 5.0, max_steps: int = 100,
                 reward: RewardConfig = _DEFAULT_REWARD, start_noise_m: float = 0.0,
                 start_noise_yaw_rad: float = 0.0, render_mode: str | None = None,
                 drive: DiffDrive = _DEFAULT_DRIVE, drive_model: str = 'physics',
                 physics_dt_s: float = PHYSICS_DT_S) -> None:
        """Build the world; see the class docstring for the arguments."""
        if render_mode is not None and render_mode not in self.metadata['render_modes']:
            raise ValueError(f'render_mode {render_mode!r} is not one of '
                             f'{self.metadata["render_modes"]}')
        if int(max_steps) < 1:
            raise ValueError(f'max_steps must be >= 1, got {max_steps}')
        if not isinstance(reward, RewardConfig):
            raise TypeError(f'reward must be a RewardConfig, got {type(reward).__name__}')
        self.maze = load_maze(maze)
        self.max_steps = int(max_steps)
        self.reward_config = reward
        self.render_mode = render_mode
        self.drive = drive
        self.features = FeatureConfig(max_range_m=max_range_m, drive=drive)
        self.start_noise_m = float(start_noise_m)
        self.start_noise_yaw_rad = float(start_noise_yaw_rad)
        if not (0.0 <= self.start_noise_m and 0.0 <= self.start_noise_yaw_rad):
            raise ValueError('start noise must be >= 0')
        start_clearance_m = self.maze.clearance_m(*self.maze.start_xy) - drive.base_radius_m
        if self.start_noise_m * math.sqrt(2.0) >= start_clearance_m:
            raise ValueError(
                f'start_noise_m {self.start_noise_m} could put the robot into an obstacle: '
                f'the start has {start_clearance_m:.3f} m clearance')
        self.world = World(self.maze, scan_rays=scan_rays, max_range_m=max_range_m,
                           drive=drive, drive_model=drive_model, physics_dt_s=physics_dt_s)
        self._feature_rays = scan_indices(self.world.scan_angle_min,
                                          self.world.scan_angle_increment,
                                          self.world.scan_rays, self.features.lidar_angles_rad)
        low_speed = np.float32(drive.wheel_speed_min_radps)
        high_speed = np.float32(drive.wheel_speed_max_radps)
        self.action_space = spaces.Box(low_speed, high_speed, shape=(2,), dtype=np.float32)
        self._wheel_bounds = (float(low_speed), float(high_speed))
        n_lidar = len(self.features.lidar_angles_rad)
        low = np.array([0.0] * n_lidar + [-math.pi, 0.0, 0.0], dtype=np.float32)
        high = np.array([1.0] * n_lidar + [math.pi, 1.0, 1.0], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._episode = Episode(self.maze.goal_xy, self.maze.goal_radius_m, self.max_steps,
                                reward)
        self._episode.start(*self.world.pose()[:2])
        self._last_wheels = (0.0, 0.0)
        self._path_xy: list[tuple[float, float]] = []

    # -- helpers ----------------------------------------------------------------------

    def _get_obs(self) -> np.ndarray:
        scan = self.world.scan(self._feature_rays)
        _, _, yaw = self.world.pose()
        linear_mps, angular_radps = self.world.velocity()
        return observation(scan, self.world.scan_angle_min, self.world.scan_angle_increment,
                           yaw, linear_mps, angular_radps, self.features)

    def _get_info(self, success: bool = False, collision: bool = False) -> dict:
        return {'success': success, 'collision': collision,
                'distance_m': self._episode.distance_m, 'pose': self.world.pose(),
                'wheel_speeds': self._last_wheels, 'steps': self._episode.steps}

    def scan(self) -> np.ndarray:
        """Return the full LiDAR scan (float32, LaserScan layout) at the current pose."""
        return self.world.scan()

    # -- Gymnasium API ----------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """
        Start an episode at the maze's start (plus start noise) or at ``options['pose']``.

        :param seed: seeds ``np_random`` (start noise)
        :param options: optional ``{'pose': (x_m, y_m, yaw_rad)}``
        :return: (observation, info)
        """
        super().reset(seed=seed)
        options = options or {}
        if options.get('pose') is not None:
            x, y, yaw = (float(value) for value in options['pose'])
            if not all(math.isfinite(value) for value in (x, y, yaw)):
                raise ValueError(f'reset pose must be finite, got {options["pose"]}')
            clearance_m = self.maze.clearance_m(x, y) - self.drive.base_radius_m
            if clearance_m <= 0.0:
                raise ValueError(f'reset pose ({x:.3f}, {y:.3f}) puts the robot into a wall '
                                 f'or an obstacle of maze {self.maze.name}')
        else:
            x, y = self.maze.start_xy
            yaw = self.maze.start_yaw
            if self.start_noise_m > 0.0:
                dx, dy = self.np_random.uniform(-self.start_noise_m, self.start_noise_m, 2)
                x, y = x + float(dx), y + float(dy)
            if self.start_noise_yaw_rad > 0.0:
                yaw += float(self.np_random.uniform(-self.start_noise_yaw_rad,
                                                    self.start_noise_yaw_rad))
        self.world.reset(x, y, yaw)
        self._episode.start(*self.world.pose()[:2])
        self._last_wheels = (0.0, 0.0)
        self._path_xy = [(x, y)]
        return self._get_obs(), self._get_info()

    def step(self, action):
        """
        Hold the wheel speeds for one control period (0.5 s).

        :param action: (left, right) wheel speeds (rad/s); clipped to the bounds
        :return: (observation, reward, terminated, truncated, info)
        :raises ValueError: for a NaN action or one of the wrong size
        """
        wheels = np.asarray(action, dtype=np.float64).reshape(-1)
        if wheels.shape != (2,):
            raise ValueError(f'action must have 2 values (left, right), got {wheels.size}')
        left_radps, right_radps = wheels.tolist()
        if math.isnan(left_radps) or math.isnan(right_radps):
            raise ValueError(f'action contains NaN: {action!r}')
        # The Box bounds as floats: the same values np.clip gives, without its overhead.
        low_radps, high_radps = self._wheel_bounds
        left_radps = min(max(left_radps, low_radps), high_radps)
        right_radps = min(max(right_radps, low_radps), high_radps)
        self._last_wheels = (left_radps, right_radps)
        collided = self.world.step(left_radps, right_radps)  # one action, 0.5 s
        x, y, _ = self.world.pose()
        outcome = self._episode.step(x, y, collided)
        self._path_xy.append((x, y))
        info = self._get_info(success=outcome.success, collision=outcome.collision)
        return self._get_obs(), outcome.reward, outcome.terminated, outcome.truncated, info

    def render(self):
        """Return an RGB top view of the maze and the path so far ('rgb_array' mode)."""
        if self.render_mode != 'rgb_array':
            return None
        from qrl_nav.render import render_rgb  # matplotlib only when rendering
        return render_rgb(self.maze, self._path_xy, self.world.pose())

    def close(self) -> None:
        """Release the physics client."""
        self.world.close()

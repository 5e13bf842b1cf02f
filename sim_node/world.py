# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The PyBullet maze world: arena, walls, obstacles, a TurtleBot 2 (Kobuki) and its LiDAR.

Each :class:`World` owns its own DIRECT-mode physics client, so several worlds coexist in
one process (vectorised environments, tests). Geometry (REP 103: x forward, y left,
z up; m, rad, s):

- ground: a plane at z = 0; walls 0.04 m thick and 0.6 m high just outside
  [0, n]^2; boxes from centre and half-extents (half-height 0.3 m); upright cylinders.
  All walls and obstacles form one static compound body, so one contact query per
  physics step covers them all.
- robot: base cylinder radius ``base_radius_m`` (0.176 m), two wheels of radius
  ``wheel_radius_m`` (0.035 m) ``wheel_separation_m`` (0.23 m) apart under velocity
  control (Bullet's joint motors, torque-limited, so the robot accelerates through tyre
  friction), and two frictionless caster balls front and back. 2.4 kg in all. The base frame
  (``base_link``) sits on the wheel axle, midway between the wheels.
- LiDAR: a planar scan cast with ``rayTestBatch`` from ``LIDAR_HEIGHT_M`` above the
  ground (above the robot's body, below the walls): ``scan_rays`` rays, LaserScan
  layout ``angle_min = -pi``, ``angle_increment = 2 pi / scan_rays``, ``+inf`` where no
  hit within ``max_range_m``.

Drive models (``drive_model``):

- ``'physics'`` (default): Bullet integrates the robot every 10 ms; the wheels' joint
  motors reach the commanded speed within a few steps and the robot moves through tyre
  friction (full speed: 0.165 m in the first action from rest, then 0.173-0.175 m per
  action; a one-wheel turn 0.76 rad per action).
- ``'kinematic'``: ideal wheels: every 10 ms the robot is put on the exact
  differential-drive arc of the commanded wheel speeds (0.175 m per full-speed action
  from the first one), Bullet only finds contacts and casts rays. About 4x the
  environment steps per CPU second (docs/benchmarks.md); no acceleration, no slip.

Collision rule (both models): after every 10 ms physics step the robot is checked for
contact with the walls and obstacles (the ground does not count). A graze in the middle
of an action is a collision even if the robot is clear again at its end; the action stops
at the first contact (the episode ends there), so the reported pose is the contact pose.
The queries are skipped for the physics steps of an action that cannot reach anything yet:
the footprint is a disc, so in ``i`` steps it moves at most ``i`` times a bound on the
speed, and the exact clearance (:meth:`~sim_node.mazes.Maze.clearance_m`) at the action's
start says from which step on a contact is possible. Bullet reports the contacts it found
at the start of a step, so a touch is reported one physics step after it happens (the
robot is then up to 3.5 mm into the obstacle at full speed).

Cost (physics model, 3x3, random actions; callgrind instruction counts): 90 % of an
environment step is inside Bullet's ``stepSimulation``, and 80 % of that is the
multibody constraint solve: four ground contacts (two wheels, two casters) of three rows
each plus the two wheel motors, five iterations, each row an articulated-body solve to
set up. Python around it (pose, clearance, contact queries, three rays) is the other
10 %. A reset builds a fresh robot body: 1.3 M instructions, a seventh of one action.

One class around one Bullet client builds the world, steps it and senses it.
"""

import functools
import math

import numpy as np
import pybullet

from qrl_nav.mdp.features import wrap_angle
from qrl_nav.mdp.kinematics import ACTION_PERIOD_S, DiffDrive, physics_steps, wheels_to_twist
from sim_node.mazes import OBSTACLE_HALF_HEIGHT_M, WALL_HEIGHT_M, WALL_THICKNESS_M, Maze, load_maze

PHYSICS_DT_S = 0.01
"""Bullet's default time step: 50 of them an action (ACTION_PERIOD_S)."""
LIDAR_HEIGHT_M = 0.25
BASE_HEIGHT_M = 0.09
BASE_BOTTOM_CLEARANCE_M = 0.015
# Kobuki is 2.35 kg; most of it in the base, the wheel modules a few hundred grams. Light
# wheels under a heavy base make the solver converge slowly (slipping starts and stops).
BASE_MASS_KG = 2.0
WHEEL_MASS_KG = 0.2
CASTER_RADIUS_M = 0.0175
# Enough torque to reach the commanded wheel speed within a few physics steps; the
# motion is then limited by tyre friction, as on the real robot.
WHEEL_MAX_TORQUE_NM = 5.0
FRICTION = 1.0
# Bullet's default is 50. The multibody contact solve is the simulator's hot spot; 5
# iterations move the robot within 2 % of 50 (measured: full speed from rest 0.1648 vs
# 0.1686 m in the first action, a one-wheel turn 0.7597 vs 0.7609 rad) and leave the
# calibration unchanged (same steps, returns within 0.01), at 40 % of the cost.
SOLVER_ITERATIONS = 5
# Bullet's default is 0.02 m: a rolling wheel's old contact points stay in its manifold
# until they are 2 cm away (three per wheel while rolling straight instead of one), and
# each costs the solver three rows, an articulated-body solve each to set up. 1 mm drops
# them at once (with random actions 5.5 points a physics step instead of 7.3; 4, one per
# wheel and caster, rolling straight): 20 % fewer instructions a step; at 50 iterations
# the motion is the same to 0.06 mm and 0.4 mrad per action, at 5 it moves an action by
# 0.8 mm and 4 mrad on average (less than 5 iterations' own error against 50: 1.7 mm,
# 12 mrad). A process-wide Bullet setting (every World sets the same value).
CONTACT_BREAKING_THRESHOLD_M = 0.001
DRIVE_MODELS = ('physics', 'kinematic')
# Contact queries are skipped for the physics steps that cannot reach anything yet
# (step index x speed bound x this factor + slack < clearance at the action's start),
# so the rule "checked after every physics step" still holds.
_REACH_FACTOR = 1.25
_REACH_SLACK_M = 0.02
_DEFAULT_DRIVE = DiffDrive()


class _Client:
    """
    A physics client: pybullet's functions bound to one client id.

    Like ``pybullet_utils.bullet_client.BulletClient``, which prints ``argv[0]=`` on
    stdout when it connects and so corrupts ``--json`` output.
    """

    def __init__(self) -> None:
        self.client_id = pybullet.connect(pybullet.DIRECT)
        # DIRECT mode still runs the built-in TinyRenderer, which builds a visual mesh
        # (a convex hull per cylinder) for every new body: 90 % of a reset's cost. Nothing
        # here renders (rays are collision queries), so unload it; loadPlugin of a loaded
        # plugin's name returns its id (-1 where the build has none).
        renderer_id = pybullet.loadPlugin('tinyRendererPlugin', physicsClientId=self.client_id)
        if renderer_id >= 0:
            pybullet.unloadPlugin(renderer_id, physicsClientId=self.client_id)

    def __getattr__(self, name: str):
        function = getattr(pybullet, name)
        if not callable(function):
            return function
        bound = functools.partial(function, physicsClientId=self.client_id)
        setattr(self, name, bound)  # cache: later lookups skip __getattr__
        return bound


class World:
    """A maze and a robot in their own PyBullet DIRECT client."""

    def __init__(self, maze: Maze | str, scan_rays: int = 360, max_range_m: float = 5.0,
                 drive: DiffDrive = _DEFAULT_DRIVE, drive_model: str = 'physics',
                 physics_dt_s: float = PHYSICS_DT_S) -> None:
        """
        Build the world.

        :param maze: a :class:`~sim_node.mazes.Maze` or a name/path for ``load_maze``
        :param scan_rays: number of LiDAR rays over the full circle (>= 1)
        :param max_range_m: LiDAR maximum range (m); farther returns read ``+inf``
        :param drive: robot geometry and wheel-speed bounds
        :param drive_model: ``'physics'`` (wheels under Bullet velocity control, the
            robot moved by tyre friction) or ``'kinematic'`` (ideal wheels: the exact
            differential-drive arc, Bullet used for contacts and rays only; ~9x faster)
        :param physics_dt_s: Bullet's time step; an environment step is
            ``ACTION_PERIOD_S`` of them (``substeps_per_action``). 0.01 (the default, the
            sweep's) or, about twice as fast, 0.02 (README, "Speed")
        """
        self.physics_dt_s = float(physics_dt_s)
        self.substeps_per_action = physics_steps(ACTION_PERIOD_S, self.physics_dt_s)
        if drive_model not in DRIVE_MODELS:
            raise ValueError(f'drive_model {drive_model!r} is not one of {DRIVE_MODELS}')
        self.drive_model = drive_model
        self.maze = load_maze(maze) if not isinstance(maze, Maze) else maze
        if int(scan_rays) < 1:
            raise ValueError(f'scan_rays must be >= 1, got {scan_rays}')
        if not (math.isfinite(max_range_m) and max_range_m > 0.0):
            raise ValueError(f'max_range_m must be positive and finite, got {max_range_m!r}')
        self.scan_rays = int(scan_rays)
        self.max_range_m = float(max_range_m)
        self.drive = drive
        self.scan_angle_min = -math.pi
        self.scan_angle_increment = 2.0 * math.pi / self.scan_rays
        self.sim_time_s = 0.0
        self._client = _Client()
        self._client.setTimeStep(self.physics_dt_s)
        self._client.setGravity(0.0, 0.0, -9.81)
        self._client.setPhysicsEngineParameter(
            numSolverIterations=SOLVER_ITERATIONS,
            contactBreakingThreshold=CONTACT_BREAKING_THRESHOLD_M)
        self._ground_id = self._build_ground()
        self._obstacles_id = self._build_obstacles()
        self._robot_shapes = self._build_robot_shapes()
        self._robot_id = self._build_robot()
        self._wheel_joints = [0, 1]
        angles = self.scan_angle_min + self.scan_angle_increment * np.arange(self.scan_rays)
        self._ray_directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        self._ray_directions_list = self._ray_directions.tolist()
        self._nan_scan = np.full(self.scan_rays, np.nan, dtype=np.float32)
        self._kinematic_pose = (0.0, 0.0, 0.0)
        self._kinematic_twist = (0.0, 0.0)
        # (x, y, yaw, forward_mps, yaw_radps) of the physics model since the last step or
        # reset; None until read (one pose and one velocity query per step, not one per use)
        self._odometry: tuple | None = None
        self.reset(*self.maze.start_xy, self.maze.start_yaw)

    # -- building ---------------------------------------------------------------------

    def _build_ground(self) -> int:
        client = self._client
        body = client.createMultiBody(0.0, client.createCollisionShape(pybullet.GEOM_PLANE))
        client.changeDynamics(body, -1, lateralFriction=FRICTION)
        return body

    def _build_obstacles(self) -> int:
        client = self._client
        size_m = self.maze.size
        half_wall_m = WALL_THICKNESS_M / 2.0
        half_span_m = size_m / 2.0 + WALL_THICKNESS_M
        types, half_extents, radii, lengths, positions = [], [], [], [], []

        def add_box(center_xy, half_xy, half_z):
            types.append(pybullet.GEOM_BOX)
            half_extents.append([half_xy[0], half_xy[1], half_z])
            radii.append(0.0)
            lengths.append(0.0)
            positions.append([center_xy[0], center_xy[1], half_z])

        # Walls just outside [0, n]^2, long enough to close the corners.
        for center_xy, half_xy in (
                ((size_m / 2.0, -half_wall_m), (half_span_m, half_wall_m)),
                ((size_m / 2.0, size_m + half_wall_m), (half_span_m, half_wall_m)),
                ((-half_wall_m, size_m / 2.0), (half_wall_m, half_span_m)),
                ((size_m + half_wall_m, size_m / 2.0), (half_wall_m, half_span_m))):
            add_box(center_xy, half_xy, WALL_HEIGHT_M / 2.0)
        for box in self.maze.boxes:
            add_box(box.center_xy, box.half_extents_xy, OBSTACLE_HALF_HEIGHT_M)
        for cylinder in self.maze.cylinders:
            types.append(pybullet.GEOM_CYLINDER)
            half_extents.append([0.0, 0.0, 0.0])
            radii.append(cylinder.radius_m)
            lengths.append(WALL_HEIGHT_M)
            positions.append([cylinder.center_xy[0], cylinder.center_xy[1],
                              WALL_HEIGHT_M / 2.0])
        shape = client.createCollisionShapeArray(
            shapeTypes=types, halfExtents=half_extents, radii=radii, lengths=lengths,
            collisionFramePositions=positions)
        return client.createMultiBody(0.0, shape, -1, [0.0, 0.0, 0.0])

    def _build_robot_shapes(self) -> tuple[int, int]:
        """Collision shapes of the robot's base and wheels, shared by every robot body."""
        client = self._client
        drive = self.drive
        radius_m = drive.wheel_radius_m
        # base_link sits on the wheel axle. Its collision shape: the body cylinder, floating
        # BASE_BOTTOM_CLEARANCE_M above the floor, and two frictionless caster balls front
        # and back that carry it (Kobuki has the same layout).
        caster_x_m = drive.base_radius_m - 2.0 * CASTER_RADIUS_M
        caster_z_m = CASTER_RADIUS_M - radius_m
        base_shape = client.createCollisionShapeArray(
            shapeTypes=[pybullet.GEOM_CYLINDER, pybullet.GEOM_SPHERE, pybullet.GEOM_SPHERE],
            radii=[drive.base_radius_m, CASTER_RADIUS_M, CASTER_RADIUS_M],
            lengths=[BASE_HEIGHT_M, 0.0, 0.0],
            collisionFramePositions=[
                [0.0, 0.0, BASE_BOTTOM_CLEARANCE_M + BASE_HEIGHT_M / 2.0 - radius_m],
                [caster_x_m, 0.0, caster_z_m], [-caster_x_m, 0.0, caster_z_m]])
        # Wheels as spheres of the wheel radius: the same rolling geometry as a disc on a
        # flat floor, with one contact point instead of a cylinder's manifold (cheaper, and
        # no edge contacts when the robot tilts).
        wheel_shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius_m)
        return base_shape, wheel_shape

    def _build_robot(self) -> int:
        client = self._client
        drive = self.drive
        radius_m = drive.wheel_radius_m
        base_shape, wheel_shape = self._robot_shapes
        half_track_m = drive.wheel_separation_m / 2.0
        identity = [0.0, 0.0, 0.0, 1.0]
        robot = client.createMultiBody(
            baseMass=BASE_MASS_KG,
            baseCollisionShapeIndex=base_shape,
            basePosition=[0.0, 0.0, radius_m],
            linkMasses=[WHEEL_MASS_KG, WHEEL_MASS_KG],
            linkCollisionShapeIndices=[wheel_shape, wheel_shape],
            linkVisualShapeIndices=[-1, -1],
            # Link 0 left (+y), link 1 right (-y).
            linkPositions=[[0.0, half_track_m, 0.0], [0.0, -half_track_m, 0.0]],
            linkOrientations=[identity, identity],
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * 2,
            linkInertialFrameOrientations=[identity] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[pybullet.JOINT_REVOLUTE, pybullet.JOINT_REVOLUTE],
            # Spin about +y: a positive wheel speed rolls the robot forward (+x).
            linkJointAxis=[[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
        client.changeDynamics(robot, -1, lateralFriction=0.0, rollingFriction=0.0,
                              spinningFriction=0.0)
        for link in (0, 1):
            client.changeDynamics(robot, link, lateralFriction=FRICTION)
        return robot

    # -- stepping ---------------------------------------------------------------------

    def reset(self, x: float, y: float, yaw: float) -> None:
        """
        Put the robot at rest at (x, y) facing yaw; the sim clock keeps running.

        :param x: position x (m)
        :param y: position y (m)
        :param yaw: heading (rad, counter-clockwise from +x)
        """
        client = self._client
        # A new robot body every episode: Bullet keeps the old body's contact manifolds,
        # warm-start impulses and pair order (restoreState does not undo them), and they
        # moved an episode's first steps by up to millimetres. With a fresh body a seeded
        # reset replays exactly, whatever ran before.
        client.removeBody(self._robot_id)
        self._robot_id = self._build_robot()
        client.resetBasePositionAndOrientation(
            self._robot_id, [x, y, self.drive.wheel_radius_m],
            client.getQuaternionFromEuler([0.0, 0.0, yaw]))
        client.resetBaseVelocity(self._robot_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        for joint in self._wheel_joints:
            client.resetJointState(self._robot_id, joint, 0.0, 0.0)
        self._set_wheel_speeds(0.0, 0.0)
        self._odometry = None
        self._kinematic_pose = (float(x), float(y), wrap_angle(float(yaw)))
        self._kinematic_twist = (0.0, 0.0)

    def _set_wheel_speeds(self, left_radps: float, right_radps: float) -> None:
        self._client.setJointMotorControlArray(
            self._robot_id, self._wheel_joints, pybullet.VELOCITY_CONTROL,
            targetVelocities=[left_radps, right_radps],
            forces=[WHEEL_MAX_TORQUE_NM, WHEEL_MAX_TORQUE_NM])

    def step(self, left_radps: float, right_radps: float, substeps: int | None = None) -> bool:
        """
        Hold wheel speeds for ``substeps`` physics steps (default: one action, 0.5 s).

        No clipping here: the environment and the node clip to the wheel-speed bounds.

        :param left_radps: left wheel speed (rad/s)
        :param right_radps: right wheel speed (rad/s)
        :param substeps: number of physics steps of ``physics_dt_s``
        :return: whether the robot touched a wall or an obstacle (checked every physics
            step; the action stops at the first contact)
        """
        substeps = self.substeps_per_action if substeps is None else int(substeps)
        if self.drive_model == 'kinematic':
            return self._step_kinematic(float(left_radps), float(right_radps), substeps)
        self._set_wheel_speeds(float(left_radps), float(right_radps))
        # The robot may still be faster than the new command (decelerating); the factor
        # covers the motors' overshoot.
        speed_bound_mps = (max(abs(self.velocity()[0]), self.drive.linear_speed_max_mps)
                           * _REACH_FACTOR)
        first_query = self._first_reachable_substep(speed_bound_mps, substeps)
        self._odometry = None
        # Bound methods in locals: this loop is the simulator's hot path.
        step_simulation = self._client.stepSimulation
        contact_points = self._client.getContactPoints
        robot_id, obstacles_id = self._robot_id, self._obstacles_id
        for index in range(substeps):
            step_simulation()
            if index >= first_query and self._touching(contact_points(robot_id, obstacles_id)):
                self.sim_time_s += (index + 1) * self.physics_dt_s
                return True
        self.sim_time_s += substeps * self.physics_dt_s
        return False

    def _first_reachable_substep(self, speed_bound_mps: float, substeps: int) -> int:
        """
        Index of the first physics step of an action in which a contact is possible.

        The footprint is a disc about ``base_link``, so turning does not move it; in
        ``i + 1`` steps it moves at most ``(i + 1) * step_reach_m``. Steps before the
        returned index cannot touch anything, so their contact queries are skipped
        (``substeps``, past the last step, for an action that cannot reach anything).

        :param speed_bound_mps: bound on the robot's speed during the action (m/s)
        :param substeps: physics steps in the action
        :return: 0-based index of the first step whose contacts must be queried
        """
        step_reach_m = speed_bound_mps * self.physics_dt_s
        gap_m = self._clearance_m() - _REACH_SLACK_M
        if gap_m <= step_reach_m:
            return 0
        if step_reach_m <= 0.0:
            return substeps  # standing (kinematic spin in place) clear of everything
        return min(substeps, math.ceil(gap_m / step_reach_m) - 1)

    @staticmethod
    def _touching(points) -> bool:
        # Manifold points can linger at a small positive distance: only touching
        # (distance <= 0, field 8) counts.
        return bool(points) and any(point[8] <= 0.0 for point in points)

    def _clearance_m(self) -> float:
        """Gap between the robot's footprint and the nearest wall or obstacle (m)."""
        x, y, _ = self.pose()
        return self.maze.clearance_m(x, y) - self.drive.base_radius_m

    def _arc_pose(self, start: tuple, linear_mps: float, angular_radps: float,
                  duration_s: float) -> tuple[float, float, float]:
        """Pose after driving a constant twist for ``duration_s`` (the exact arc)."""
        x, y, yaw = start
        turn_rad = angular_radps * duration_s
        if abs(turn_rad) < 1e-9:
            return (x + linear_mps * duration_s * math.cos(yaw),
                    y + linear_mps * duration_s * math.sin(yaw), yaw)
        radius_m = linear_mps / angular_radps
        return (x + radius_m * (math.sin(yaw + turn_rad) - math.sin(yaw)),
                y - radius_m * (math.cos(yaw + turn_rad) - math.cos(yaw)),
                wrap_angle(yaw + turn_rad))

    def _step_kinematic(self, left_radps: float, right_radps: float, substeps: int) -> bool:
        drive = self.drive
        linear_mps, angular_radps = wheels_to_twist(left_radps, right_radps,
                                                    drive.wheel_radius_m,
                                                    drive.wheel_separation_m)
        self._kinematic_twist = (linear_mps, angular_radps)
        start = self._kinematic_pose
        duration_s = substeps * self.physics_dt_s
        first_query = self._first_reachable_substep(abs(linear_mps), substeps)  # exact speed
        if first_query >= substeps:
            self._kinematic_pose = self._arc_pose(start, linear_mps, angular_radps, duration_s)
            self.sim_time_s += duration_s
            return False
        client = self._client
        height_m = drive.wheel_radius_m
        for index in range(first_query + 1, substeps + 1):
            pose = self._arc_pose(start, linear_mps, angular_radps, index * self.physics_dt_s)
            self._kinematic_pose = pose
            client.resetBasePositionAndOrientation(
                self._robot_id, [pose[0], pose[1], height_m],
                [0.0, 0.0, math.sin(pose[2] / 2.0), math.cos(pose[2] / 2.0)])
            client.performCollisionDetection()
            if self._touching(client.getContactPoints(self._robot_id, self._obstacles_id)):
                self._kinematic_twist = (0.0, 0.0)  # the bumper stops the robot
                self.sim_time_s += index * self.physics_dt_s
                return True
        self.sim_time_s += duration_s
        return False

    # -- sensing ----------------------------------------------------------------------

    def pose(self) -> tuple[float, float, float]:
        """Return the robot pose (x_m, y_m, yaw_rad) of ``base_link`` in the world frame."""
        if self.drive_model == 'kinematic':
            return self._kinematic_pose
        return self._read_odometry()[:3]

    def velocity(self) -> tuple[float, float]:
        """Return (linear_mps, angular_radps) in the body frame, as odometry's twist reports."""
        if self.drive_model == 'kinematic':
            return self._kinematic_twist
        return self._read_odometry()[3:]

    def _read_odometry(self) -> tuple[float, float, float, float, float]:
        """(x_m, y_m, yaw_rad, forward_mps, yaw_radps) of the physics model, read once per step."""
        if self._odometry is None:
            client, robot_id = self._client, self._robot_id
            position, orientation = client.getBasePositionAndOrientation(robot_id)
            linear, angular = client.getBaseVelocity(robot_id)
            qx, qy, qz, qw = orientation
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            forward_mps = linear[0] * math.cos(yaw) + linear[1] * math.sin(yaw)
            self._odometry = (float(position[0]), float(position[1]), yaw,
                              float(forward_mps), float(angular[2]))
        return self._odometry

    def scan(self, ray_indices=None) -> np.ndarray:
        """
        Cast the planar LiDAR scan, or only some of its rays.

        Each ray is cast on its own, so casting a subset gives bit-for-bit the values the
        full scan has at those indices (the environment casts only the three feature
        rays; the ROS node publishes the full scan).

        :param ray_indices: indices of the rays to cast; None for all
        :return: float32 array of ``scan_rays`` ranges (m), ray ``i`` at ``scan_angle_min
            + i * scan_angle_increment`` relative to the heading; ``+inf`` for no hit
            within ``max_range_m``; NaN for rays not cast (REP 117: invalid)
        """
        x, y, yaw = self.pose()
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        max_range_m = self.max_range_m
        if ray_indices is None:
            directions = self._ray_directions
            rays_to = np.empty((self.scan_rays, 3))
            rays_to[:, 0] = x + max_range_m * (directions[:, 0] * cos_yaw
                                                - directions[:, 1] * sin_yaw)
            rays_to[:, 1] = y + max_range_m * (directions[:, 0] * sin_yaw
                                                + directions[:, 1] * cos_yaw)
            rays_to[:, 2] = LIDAR_HEIGHT_M
            rays_to = rays_to.tolist()
        else:
            # A few rays (the environment's three): plain floats, the same IEEE operations
            # as the array expression above, so the same endpoints bit for bit.
            ray_indices = [int(index) for index in ray_indices]
            rays_to = [[x + max_range_m * (dx * cos_yaw - dy * sin_yaw),
                        y + max_range_m * (dx * sin_yaw + dy * cos_yaw), LIDAR_HEIGHT_M]
                       for dx, dy in (self._ray_directions_list[i] for i in ray_indices)]
        rays_from = [[x, y, LIDAR_HEIGHT_M]] * len(rays_to)
        # One thread: worker threads cost more than they save for a few hundred rays
        # and would compete with training processes for the cores.
        results = self._client.rayTestBatch(rays_from, rays_to, numThreads=1)
        ranges = [hit[2] * max_range_m if hit[0] >= 0 else math.inf for hit in results]
        if ray_indices is None:
            return np.array(ranges, dtype=np.float32)
        scan = self._nan_scan.copy()
        scan[ray_indices] = ranges
        return scan

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None

    def __del__(self) -> None:
        """Release the physics client if the owner forgot to."""
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn modules down
            pass

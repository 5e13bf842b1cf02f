# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
sim_node: the maze world behind ROS 2 topics (``ros2 run qrl_nav sim_node``).

Topics (REP 103/105, SI units; every stamp is sim time, also published on ``/clock``):

=================  ====================================  ========  ============================
topic              type                                  QoS       meaning
=================  ====================================  ========  ============================
``scan``           sensor_msgs/LaserScan                 sensor    full LiDAR scan, frame
                                                                   ``base_scan``; ray i at
                                                                   angle_min + i increment,
                                                                   angle_min = -pi, +inf = no
                                                                   return within range_max
``odom``           nav_msgs/Odometry                     reliable  ``odom`` -> ``base_link``;
                                                                   the odom frame is the maze
                                                                   frame (start at (0.5, 0.5));
                                                                   twist in ``base_link``
``collision``      std_msgs/Bool                         reliable  contact with a wall or an
                                                                   obstacle during the last
                                                                   control period (one per new
                                                                   observation, never resent)
``/clock``         rosgraph_msgs/Clock                   reliable  sim time (only while
                                                                   subscribed)
``/tf``            tf2_msgs/TFMessage                    reliable  odom -> base_link (only
                                                                   while subscribed)
``/tf_static``     tf2_msgs/TFMessage                    latched   map -> odom (identity: the
                                                                   odometry is exact; off with
                                                                   publish_map_to_odom) and
                                                                   base_link -> base_scan
``map``            nav_msgs/OccupancyGrid                latched   the maze, frame ``map``,
                                                                   5 cm cells, 100 = wall
``goal_marker``    visualization_msgs/Marker             latched   the goal disc (cylinder)
``path``           nav_msgs/Path                         reliable  the episode's poses so far
                                                                   (only while subscribed)
``cmd_vel``        geometry_msgs/Twist or TwistStamped   reliable  ``cmd_type`` 'twist' /
                                                                   'twist_stamped'; converted
                                                                   with the drive kinematics
``wheel_cmd``      std_msgs/Float32MultiArray            reliable  ``cmd_type`` 'wheels':
                                                                   ``data = [left, right]``
                                                                   wheel speeds (rad/s)
``initialpose``    geometry_msgs/PoseWithCovarianceSt.   reliable  reset the robot to this pose
=================  ====================================  ========  ============================

Latched topics (reliable, transient local, depth 1) reach subscribers that join later,
such as RViz, Foxglove or a recorder. Commands are clipped to the wheel-speed bounds of
:class:`~qrl_nav.mdp.kinematics.DiffDrive` and rounded to float32, the dtype of
``MazeEnv``'s action space, so a command over topics applies exactly the wheel speeds the
in-process environment applies for the same action.
A command with a NaN or an inf is ignored with a (throttled) warning.

Lockstep protocol (``lockstep: true``; what makes topic training reproducible):

1. Every new observation is published as ``/clock``, ``collision``, ``scan``, ``odom``,
   ``/tf``, all stamped with the same sim time ``S``. Sim time is an integer count of
   nanoseconds that only moves forward: one control period (0.5 s) per applied command,
   one physics tick (10 ms) per reset, so every observation has its own stamp. At
   start-up the world is reset to the maze start and that observation is published.
2. The sim then waits for exactly one *answer* to observation ``S``: a command or a
   reset. A TwistStamped or an ``initialpose`` answers ``S`` only if its
   ``header.stamp`` equals ``S``; Twist and wheel commands carry no stamp and answer
   whichever observation is pending. Everything else (a second answer, a stamp of an
   older observation) is dropped, so a late command can never move the next episode.
   An ``initialpose`` stamped zero resets unconditionally (for tools that do not know
   the protocol; RViz stamps its poses with the current time, so use it free-running).
3. A command advances the world one control period (50 x 10 ms physics steps; the step
   stops at the first contact) and publishes the next observation; a reset places the
   robot at rest at the pose (exactly the maze start when the pose is the maze start)
   and publishes the fresh observation with ``collision`` false.
4. While unanswered, ``scan``, ``odom`` and ``/clock`` of ``S`` are resent every
   ``resend_period_s`` (same stamp), so a late-joining or lossy peer still gets them;
   ``collision`` is not resent, so a subscriber can pair each ``collision`` with the first
   new stamp after its own answer.

Free-running (``lockstep: false``): the world advances one control period per
``control_period_s`` of wall time with the latest command (zero wheels after
``cmd_timeout_s`` without one), as a real robot would; resets apply at once.

The module is a little over the usual length: this docstring is the node's interface (the
topic table and the protocol), and the parameter table sits next to the code that reads it.
"""

import array
import dataclasses
import inspect
import math
import time

import numpy as np

from qrl_nav import transport
from qrl_nav.mdp.features import yaw_from_quaternion
from qrl_nav.mdp.kinematics import DiffDrive, clip_wheels, twist_command
from qrl_nav.nodes.common import (
    DRIVE_PARAMETERS,
    MAX_RANGE,
    Param,
    Throttle,
    declare_parameters,
    drive_from,
    on_live_change,
    run_node,
)
from qrl_nav.transport import msgs
from sim_node.mazes import load_maze
from sim_node.world import LIDAR_HEIGHT_M, PHYSICS_DT_S, World

CMD_TYPES = ('twist', 'twist_stamped', 'wheels')
NS_PER_S = 1_000_000_000
_WORLD_DEFAULTS = inspect.signature(World).parameters
# A reset pose this close to the maze start is taken as the start itself (quaternion
# round trips are not bit exact).
_START_TOLERANCE = 1e-9
_OPTIONAL_TOPICS = ('clock', 'tf', 'path')
MAP_RESOLUTION_M = 0.05
GOAL_COLOR_RGBA = (0.1, 0.8, 0.2, 0.6)
MARKER_CYLINDER = 3  # visualization_msgs/Marker.CYLINDER

PARAMETERS = {
    'maze': Param('3x3', 'maze name (3x3, 4x4, 5x5) or the path of a maze YAML file'),
    'lockstep': Param(True, 'true: one control period of sim time per command (training); '
                            'false: advance at the wall-clock rate, as a real robot'),
    'control_period_s': Param(0.5, 'sim time per command (s; whole physics steps)', 0.01,
                              10.0),
    'physics_dt_s': Param(PHYSICS_DT_S, "Bullet's time step (s); 0.02 halves the physics' cost",
                          0.001, 0.1),
    'scan_rays': Param(_WORLD_DEFAULTS['scan_rays'].default,
                       'LiDAR rays over the full circle, the first at -pi', 3, 4096),
    'max_range_m': dataclasses.replace(MAX_RANGE, description='LiDAR range (m); farther '
                                                              'reads +inf'),
    'cmd_type': Param('twist', "'twist' or 'twist_stamped' on cmd_vel, or 'wheels' on "
                               'wheel_cmd', choices=CMD_TYPES),
    **DRIVE_PARAMETERS,
    'resend_period_s': Param(1.0, 'lockstep: resend an unanswered observation this often (s)',
                             0.05, 60.0),
    'cmd_timeout_s': Param(1.0, 'free-running: zero wheels after this long without a command '
                                '(s)', 0.0, 60.0, live=True),
    'publish_map_to_odom': Param(True, 'publish map -> odom (identity) on /tf_static; false '
                                       'when a localiser of your own (AMCL) publishes it'),
}


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """
    Return the quaternion (x, y, z, w) of a rotation by ``yaw_rad`` about z.

    :param yaw_rad: heading (rad)
    :return: (0, 0, sin(yaw / 2), cos(yaw / 2))
    """
    return 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def finite_or_none(first: float, second: float, convert, drive: DiffDrive):
    """
    Convert a command's two numbers to wheel speeds, or None when either is NaN or inf.

    An infinite speed is no command anyone means (clipping (0.1, inf) would turn it into
    full speed on one wheel), so a node drops it as it drops NaN.

    :param first: linear speed (m/s) or left wheel speed (rad/s)
    :param second: yaw rate (rad/s) or right wheel speed (rad/s)
    :param convert: :func:`twist_command` or :func:`clip_wheels`
    :param drive: geometry and bounds
    :return: the applied (left, right) rad/s, or None
    """
    if not (math.isfinite(first) and math.isfinite(second)):
        return None
    return convert(first, second, drive)


class Simulator:
    """
    The world plus the lockstep bookkeeping, free of any middleware (see the module doc).

    Methods return the messages to publish as ``{topic: msg}`` (empty when nothing is due).
    """

    def __init__(self, maze: str, scan_rays: int, max_range_m: float, control_period_s: float,
                 drive: DiffDrive, lockstep: bool, physics_dt_s: float = PHYSICS_DT_S) -> None:
        self.maze = load_maze(maze)
        self.drive = drive
        self.lockstep = lockstep
        self.substeps = max(1, round(control_period_s / physics_dt_s))
        self.control_period_ns = round(self.substeps * physics_dt_s * NS_PER_S)
        self.reset_tick_ns = round(physics_dt_s * NS_PER_S)  # a reset: one physics step
        self.world = World(self.maze, scan_rays=scan_rays, max_range_m=max_range_m,
                           drive=drive, physics_dt_s=physics_dt_s)
        self.sim_time_ns = 0
        self.map_to_odom = True  # map -> odom on tf_static (publish_map_to_odom)
        self.pending_stamp_ns = None  # the observation waiting for an answer (lockstep)
        self.answered = True
        self.collided = False
        self.wheels = (0.0, 0.0)
        self.dropped = 0
        self.steps = 0
        self.last_observation: dict = {}
        self.path: list = []  # PoseStamped of the episode so far

    # -- answers ------------------------------------------------------------------------

    def accepts(self, stamp_ns: int | None) -> bool:
        """
        Whether an answer with this stamp (None: unstamped) may be applied now.

        :param stamp_ns: the answer's ``header.stamp`` in ns, or None
        :return: True in free-running mode; in lockstep, for the first answer to the
            pending observation
        """
        if not self.lockstep:
            return True
        if self.answered or (stamp_ns is not None and stamp_ns != self.pending_stamp_ns):
            self.dropped += 1
            return False
        return True

    def command(self, wheels: tuple[float, float] | None, stamp_ns: int | None = None) -> dict:
        """
        Take a wheel command; in lockstep, step and return the next observation.

        :param wheels: clipped (left, right) from :func:`clip_wheels`, None for a bad one
        :param stamp_ns: the command's stamp (TwistStamped), None for unstamped commands
        :return: messages to publish
        """
        if wheels is None or not self.accepts(stamp_ns):
            return {}
        self.wheels = wheels
        if not self.lockstep:
            return {}
        return self.step()

    def step(self) -> dict:
        """Advance one control period with the current wheel speeds; return the observation."""
        self.collided = self.world.step(self.wheels[0], self.wheels[1], self.substeps)
        self.sim_time_ns += self.control_period_ns
        self.steps += 1
        return self.observation()

    def reset(self, x: float, y: float, yaw: float, stamp_ns: int | None = None) -> dict:
        """
        Put the robot at rest at a pose and return the fresh observation.

        :param x: position x (m, maze frame)
        :param y: position y (m)
        :param yaw: heading (rad)
        :param stamp_ns: the request's stamp; 0 or None resets unconditionally
        :return: messages to publish
        :raises ValueError: for a non-finite pose or one inside a wall or an obstacle
        """
        if not all(math.isfinite(value) for value in (x, y, yaw)):
            raise ValueError(f'reset pose must be finite, got ({x}, {y}, {yaw})')
        if self.maze.clearance_m(x, y) - self.drive.base_radius_m <= 0.0:
            raise ValueError(f'reset pose ({x:.3f}, {y:.3f}) puts the robot into a wall or an '
                             f'obstacle of maze {self.maze.name}')
        if stamp_ns and not self.accepts(stamp_ns):
            return {}
        start_x, start_y = self.maze.start_xy
        if (abs(x - start_x) <= _START_TOLERANCE and abs(y - start_y) <= _START_TOLERANCE
                and abs(yaw - self.maze.start_yaw) <= _START_TOLERANCE):
            x, y, yaw = float(start_x), float(start_y), float(self.maze.start_yaw)
        self.world.reset(x, y, yaw)
        self.wheels = (0.0, 0.0)
        self.collided = False
        self.sim_time_ns += self.reset_tick_ns
        self.path = []
        return self.observation()

    # -- observations -------------------------------------------------------------------

    def observation(self) -> dict:
        """Build the messages of the current state, stamped with the sim time; mark pending."""
        stamp = transport.ns_to_time(self.sim_time_ns)
        x, y, yaw = self.world.pose()
        linear_mps, angular_radps = self.world.velocity()
        # float32 ranges as array('f'): rclpy takes it as is (+inf included), DDS lists it.
        ranges = self.world.scan().astype(np.float32)
        world = self.world
        scan = msgs.LaserScan(
            angle_min=world.scan_angle_min,
            angle_max=world.scan_angle_min + (world.scan_rays - 1) * world.scan_angle_increment,
            angle_increment=world.scan_angle_increment, time_increment=0.0,
            scan_time=self.control_period_ns / NS_PER_S, range_min=0.0,
            range_max=world.max_range_m, ranges=array.array('f', ranges.tobytes()))
        scan.header.stamp, scan.header.frame_id = stamp, 'base_scan'
        qx, qy, qz, qw = yaw_quaternion(yaw)
        odom = msgs.Odometry(child_frame_id='base_link')
        odom.header.stamp, odom.header.frame_id = stamp, 'odom'
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        orientation = odom.pose.pose.orientation
        orientation.x, orientation.y, orientation.z, orientation.w = qx, qy, qz, qw
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = linear_mps, angular_radps
        transform = msgs.TransformStamped(child_frame_id='base_link')
        transform.header.stamp, transform.header.frame_id = stamp, 'odom'
        transform.transform.translation.x, transform.transform.translation.y = x, y
        rotation = transform.transform.rotation
        rotation.x, rotation.y, rotation.z, rotation.w = qx, qy, qz, qw
        self.pending_stamp_ns, self.answered = self.sim_time_ns, False
        self.path.append(msgs.PoseStamped(header=odom.header, pose=odom.pose.pose))
        self.last_observation = {
            'clock': msgs.Clock(clock=stamp), 'collision': msgs.Bool(data=bool(self.collided)),
            'scan': scan, 'odom': odom, 'tf': msgs.TFMessage(transforms=[transform])}
        return self.last_observation

    def path_message(self):
        """Return the episode's path so far (nav_msgs/Path, frame ``odom``)."""
        path = msgs.Path(poses=list(self.path))
        if self.path:
            path.header = self.path[-1].header
        return path

    def static_messages(self) -> dict:
        """Return what never changes: ``tf_static``, the ``map`` and the ``goal_marker``."""
        stamp = transport.ns_to_time(self.sim_time_ns)
        map_to_odom = msgs.TransformStamped(child_frame_id='odom')
        map_to_odom.header.stamp, map_to_odom.header.frame_id = stamp, 'map'
        scanner = msgs.TransformStamped(child_frame_id='base_scan')
        scanner.header.stamp, scanner.header.frame_id = stamp, 'base_link'
        # base_link is on the wheel axle, the LiDAR LIDAR_HEIGHT_M above the floor.
        scanner.transform.translation.z = LIDAR_HEIGHT_M - self.drive.wheel_radius_m
        rows, origin_m = self.maze.occupancy(MAP_RESOLUTION_M)
        grid = msgs.OccupancyGrid(data=array.array('b', [cell for row in rows for cell in row]))
        grid.header.stamp, grid.header.frame_id = stamp, 'map'
        grid.info.map_load_time, grid.info.resolution = stamp, MAP_RESOLUTION_M
        grid.info.width, grid.info.height = len(rows[0]), len(rows)
        grid.info.origin.position.x = grid.info.origin.position.y = origin_m
        goal = msgs.Marker(ns='goal', id=0, type=MARKER_CYLINDER, frame_locked=True)
        goal.header.stamp, goal.header.frame_id = stamp, 'map'
        goal.pose.position.x, goal.pose.position.y = map(float, self.maze.goal_xy)
        goal.scale.x = goal.scale.y = 2.0 * self.maze.goal_radius_m
        goal.scale.z = 0.02
        goal.color.r, goal.color.g, goal.color.b, goal.color.a = GOAL_COLOR_RGBA
        transforms = [map_to_odom, scanner] if self.map_to_odom else [scanner]
        return {'tf_static': msgs.TFMessage(transforms=transforms), 'map': grid,
                'goal_marker': goal}

    def resend(self) -> dict:
        """Return the pending observation again (lockstep), without ``collision``."""
        if not self.lockstep or self.answered or not self.last_observation:
            return {}
        return {topic: msg for topic, msg in self.last_observation.items()
                if topic != 'collision'}

    def close(self) -> None:
        self.world.close()


class SimNode(transport.Node):
    """The ROS shell around :class:`Simulator`: parameters, QoS, topics, timers."""

    def __init__(self) -> None:
        super().__init__('sim_node')
        values = declare_parameters(self, PARAMETERS)
        self.cmd_type, lockstep = values['cmd_type'], values['lockstep']
        self.cmd_timeout_s = values['cmd_timeout_s']
        on_live_change(self, {'cmd_timeout_s': lambda value: setattr(self, 'cmd_timeout_s',
                                                                     value)})
        self.sim = Simulator(values['maze'], values['scan_rays'], values['max_range_m'],
                             values['control_period_s'], drive_from(values), lockstep,
                             values['physics_dt_s'])
        self.sim.map_to_odom = values['publish_map_to_odom']
        self.last_cmd_s = time.monotonic()
        self.throttle = Throttle(1.0)

        sensor_qos, reliable_qos = transport.SENSOR_QOS, transport.RELIABLE_QOS
        latched_qos = transport.LATCHED_QOS
        self.pubs = {
            'clock': self.create_publisher(msgs.Clock, '/clock', reliable_qos),
            'collision': self.create_publisher(msgs.Bool, 'collision', reliable_qos),
            'scan': self.create_publisher(msgs.LaserScan, 'scan', sensor_qos),
            'odom': self.create_publisher(msgs.Odometry, 'odom', reliable_qos),
            'tf': self.create_publisher(msgs.TFMessage, '/tf', reliable_qos),
            'path': self.create_publisher(msgs.Path, 'path', reliable_qos),
            'tf_static': self.create_publisher(msgs.TFMessage, '/tf_static', latched_qos),
            'map': self.create_publisher(msgs.OccupancyGrid, 'map', latched_qos),
            'goal_marker': self.create_publisher(msgs.Marker, 'goal_marker', latched_qos),
        }
        if self.cmd_type == 'wheels':
            self.create_subscription(msgs.Float32MultiArray, 'wheel_cmd', self.wheels_callback,
                                     reliable_qos)
        elif self.cmd_type == 'twist_stamped':
            self.create_subscription(msgs.TwistStamped, 'cmd_vel', self.twist_stamped_callback,
                                     reliable_qos)
        else:
            self.create_subscription(msgs.Twist, 'cmd_vel', self.twist_callback, reliable_qos)
        self.create_subscription(msgs.PoseWithCovarianceStamped, 'initialpose',
                                 self.initialpose_callback, reliable_qos)

        if lockstep:
            self.create_timer(values['resend_period_s'], self.resend_callback)
        else:
            self.create_timer(values['control_period_s'], self.step_callback)
        self.publish(self.sim.static_messages())
        start_x, start_y = self.sim.maze.start_xy
        self.publish(self.sim.reset(start_x, start_y, self.sim.maze.start_yaw))
        self.get_logger().info(
            f'maze {self.sim.maze.name}, {"lockstep" if lockstep else "free-running"}, '
            f'{values["scan_rays"]} rays, cmd_type {self.cmd_type}')

    def publish(self, messages: dict) -> None:
        """Publish messages by topic key; a new observation brings the path along."""
        if 'collision' in messages:  # a new observation (resends carry no collision)
            messages = {**messages, 'path': self.sim.path_message}
        for topic, msg in messages.items():
            publisher = self.pubs[topic]
            # /clock, /tf, path only when someone listens: each write costs a lockstep step.
            if topic in _OPTIONAL_TOPICS and not publisher.get_subscription_count():
                continue
            publisher.publish(msg() if callable(msg) else msg)

    def twist_callback(self, msg) -> None:
        self.on_command(finite_or_none(msg.linear.x, msg.angular.z, twist_command,
                                       self.sim.drive))

    def twist_stamped_callback(self, msg) -> None:
        twist = msg.twist
        self.on_command(finite_or_none(twist.linear.x, twist.angular.z, twist_command,
                                       self.sim.drive),
                        transport.time_to_ns(msg.header.stamp))

    def wheels_callback(self, msg) -> None:
        if len(msg.data) != 2:
            if self.throttle('wheel_cmd'):
                self.get_logger().warn(f'wheel_cmd needs [left, right], got {len(msg.data)} '
                                       'values')
            return
        self.on_command(finite_or_none(msg.data[0], msg.data[1], clip_wheels, self.sim.drive))

    def on_command(self, wheels, stamp_ns: int | None = None) -> None:
        if wheels is None:
            if self.throttle('nan'):
                self.get_logger().warn('ignoring a command with NaN or inf')
            return
        self.last_cmd_s = time.monotonic()
        self.publish(self.sim.command(wheels, stamp_ns))

    def initialpose_callback(self, msg) -> None:
        pose = msg.pose.pose
        q = pose.orientation
        try:
            yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
            self.publish(self.sim.reset(pose.position.x, pose.position.y, yaw,
                                        transport.time_to_ns(msg.header.stamp)))
        except ValueError as error:
            if self.throttle('initialpose'):
                self.get_logger().warn(f'ignoring initialpose: {error}')

    def resend_callback(self) -> None:
        self.publish(self.sim.resend())

    def step_callback(self) -> None:
        if time.monotonic() - self.last_cmd_s > self.cmd_timeout_s:
            self.sim.wheels = (0.0, 0.0)
        self.publish(self.sim.step())

    def destroy_node(self) -> None:
        self.sim.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(SimNode, args)


if __name__ == '__main__':
    main()

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
agent_node: policy inference for any differential-drive robot (``ros2 run qrl_nav agent_node``).

Subscribes ``scan`` (sensor_msgs/LaserScan, any layout: -pi..pi or 0..2pi, any ray count,
+inf = no return; the rays nearest ``lidar_angles_rad`` are used) and ``odom``
(nav_msgs/Odometry, twist in the body frame), computes the six features with
:func:`qrl_nav.mdp.features.observation`, runs the actor (wheel speeds in rad/s) and publishes
``cmd_vel`` as geometry_msgs/Twist or TwistStamped (``cmd_type``), converted with the
drive's kinematics (``wheel_radius_m``, ``wheel_separation_m``).

- ``lockstep: false``: a command every ``1 / rate_hz`` s of wall time from the latest
  scan and odom. ``lockstep: true``: one command per new observation, i.e. per scan/odom
  pair with equal stamps, stamped (TwistStamped) with that observation's stamp; a resent
  observation gets the same command again (the sim drops duplicates by stamp).
- Watchdog: when the last scan or odom arrived more than ``watchdog_timeout_s`` ago (wall
  time), the command is zero (free-running: every tick; lockstep: once, stamped with the
  wall clock, never an observation's sim time, so that as a TwistStamped it answers no
  observation, ``use_sim_time`` or not; an unstamped Twist zero is a valid answer to a
  lockstep sim). The node never publishes NaN: a NaN ray, a scan that does not cover the
  wanted angles, a bad orientation or a NaN action give a zero command and a throttled
  warning.
- Shutdown (Ctrl-C, SIGTERM, the end of a launch): one last zero command, and a wait of
  up to ``SHUTDOWN_ACK_S`` for reliable subscribers to acknowledge it, so a robot does not
  keep driving on the last command.
- ``exploration_noise`` > 0 (training) adds N(0, std) rad/s per wheel from a generator
  seeded with ``seed``, clipped to the actor's action bounds.
- ``policy_weights`` (std_msgs/Float32MultiArray): a flat weight vector as
  :func:`qrl_nav.learner.ddpg.flat_parameters` writes it replaces the actor's weights, only
  with ``accept_policy_weights: true`` (``train.launch.py`` sets it; the default, the
  deploy launch and a bare ``ros2 run`` refuse them, so nobody on the DDS domain can
  replace a deployed policy). It is read-only: ``ros2 param set`` cannot open it. Every
  accepted update is logged with its publisher as the transport knows it (DDS: the
  writer's GUID; rclpy: the node and gid the graph shows on the topic). A refused vector
  (not enabled, wrong length, NaN or inf) is counted and logged at most once per
  ``WEIGHTS_WARN_PERIOD_S``; a message larger than the actor's vector is dropped before
  it is decoded.

``policy`` is a shipped policy name, a ``policy.pt``, a run directory, a ``checkpoint.pt``,
or a zoo model name (``c_7_7``, ``q_8_5``: fresh, untrained weights, for training where
``policy_weights`` brings the learner's). A model name is refused unless
``allow_untrained: true`` (``train.launch.py`` sets it): a forgotten maze suffix
(``c_256_256`` for ``c_256_256_3x3``) must not drive a robot at random.

The policy carries its observation contract: the LiDAR range that maps to feature 1.0
(``max_range_m`` in a run's metadata; policies without it, the shipped ones among them,
were trained with the default 5 m, as is every run of this project). The robot's LiDAR
only decides which rays are ``inf`` (no return: feature 1.0); one whose ``range_max`` is
shorter gets one warning. ``max_range_override_m`` > 0 replaces
the policy's range, with a warning: the policy then sees other features than it learned on.

Commands beyond the robot's ``max_linear_mps`` / ``max_angular_radps`` (0: no limit; the
robot profiles in ``config/robots/`` set them) are scaled down to them, logged once.

QoS: the scan is sensor data (best effort, as ROS 2 LiDAR drivers publish it). In
free-running mode odometry is taken best effort too, which matches reliable and
best-effort publishers alike; lockstep keeps it reliable, as reproducible training needs.

Every parameter is in ``PARAMETERS`` (``ros2 param describe /agent_node <name>``);
``exploration_noise`` and ``watchdog_timeout_s`` can change while the node runs, the
others are read at start.
"""

from collections.abc import Callable
import math
from pathlib import Path
import time

import numpy as np
import torch

from qrl_nav import transport
from qrl_nav.errors import CheckpointError, ConfigError
from qrl_nav.learner.checkpoint import (
    CHECKPOINT_FORMAT,
    MODEL_OPTIONS,
    load_file,
    load_policy,
    load_weights,
    model_options,
    shipped_policies,
)
from qrl_nav.learner.ddpg import load_flat_parameters
from qrl_nav.mdp.features import LIDAR_ANGLES_RAD, FeatureConfig, observation_from_messages
from qrl_nav.mdp.kinematics import wheels_to_twist
from qrl_nav.nodes.common import (
    WHEEL_PARAMETERS,
    Param,
    Throttle,
    declare_parameters,
    drive_from,
    on_live_change,
    run_node,
)
from qrl_nav.nodes.model_params import MODEL_OPTION_PARAMETERS
from qrl_nav.transport import msgs

CMD_TYPES = ('twist', 'twist_stamped')
WATCHDOG_TICK_S = 0.05
SHUTDOWN_ACK_S = 0.5
WEIGHTS_WARN_PERIOD_S = 10.0
# A Float32MultiArray of n floats with an empty layout takes 16 + 4 n bytes; the rest is
# room for a layout (dimension labels) a publisher may add.
WEIGHTS_LAYOUT_BYTES = 4096

PARAMETERS = {
    'policy': Param('', 'shipped policy name (qrl-nav policies), policy.pt, run directory, '
                        'checkpoint.pt, or a zoo model name with fresh weights (training)'),
    'lidar_angles_rad': Param(list(LIDAR_ANGLES_RAD),
                              'directions of the LiDAR features f1..f3 (rad, counter-clockwise '
                              'from straight ahead)'),
    'max_range_override_m': Param(0.0, "LiDAR range that maps to feature 1.0 instead of the "
                                       "policy's own (m; 0: the policy's, as it was trained); "
                                       'warns', 0.0, 100.0),
    'allow_untrained': Param(False, 'run a bare model name with fresh, untrained weights '
                                    '(training with trainer_node; train.launch.py sets true)'),
    **WHEEL_PARAMETERS,
    'max_linear_mps': Param(0.0, "the robot's forward speed limit (m/s); faster commands are "
                                 'scaled down to it; 0: none', 0.0, 100.0),
    'max_angular_radps': Param(0.0, "the robot's turn rate limit (rad/s); faster commands are "
                                    'scaled down to it; 0: none', 0.0, 100.0),
    'cmd_type': Param('twist', 'message type on cmd_vel', choices=CMD_TYPES),
    'rate_hz': Param(2.0, 'command rate when free-running (Hz). 2.0: the 0.5 s action the '
                          'policy was trained with; a higher rate decides more often on '
                          'fresher scans, a timing the policy never saw in training',
                     0.1, 100.0),
    'lockstep': Param(False, 'true: one command per new scan/odom pair with equal stamps '
                             '(training with sim_node); false: rate_hz on wall time'),
    'watchdog_timeout_s': Param(0.5, 'zero command when scan or odom is older than this (s)',
                                0.05, 60.0, live=True),
    'exploration_noise': Param(0.0, 'std of the Gaussian noise added per wheel (rad/s); '
                                    'training only', 0.0, 10.0, live=True),
    'seed': Param(0, 'seed of the exploration noise and of fresh model weights', 0, 2**31 - 1),
    'accept_policy_weights': Param(False, 'take new actor weights on policy_weights (training '
                                          'with trainer_node; train.launch.py sets true); '
                                          'false: refuse them, whoever publishes'),
    'threads': Param(1, 'torch threads', 1, 256),
    # For a bare model name only (trainer_node's learner): they must match trainer_node's.
    **MODEL_OPTION_PARAMETERS,
}


def untrained_error(policy: str) -> ConfigError:
    """Return the refusal of a bare model name, naming the switch and the trained policies."""
    shipped = shipped_policies()
    matching = [name for name in shipped if name.startswith(f'{policy}_')]
    return ConfigError(f'policy {policy!r} is a model name: its weights would be fresh and '
                       f'untrained. Name a trained policy ({", ".join(matching or shipped)}, '
                       f'a policy.pt or a run directory), or set allow_untrained:=true to run '
                       f'untrained weights (training with trainer_node)')


def load_actor(policy: str, seed: int = 0, options: dict | None = None,
               allow_untrained: bool = True) -> tuple[torch.nn.Module, str, dict]:
    """
    Build the actor named by the ``policy`` parameter (see the module docstring).

    :param policy: shipped name, policy file, run directory, checkpoint file or model name
    :param seed: seed of the initial weights for a bare model name
    :param options: model options (``checkpoint.MODEL_OPTIONS``) of a bare model name; files
        carry their own
    :param allow_untrained: accept a bare model name (else a ConfigError names the switch)
    :return: (actor in eval mode, a description for the log, the policy's metadata: empty
        for a checkpoint or a model name)
    :raises CheckpointError: when nothing matches
    """
    from qrl_nav.models.zoo import build_actor_critic, parse_model_name

    if not policy:
        raise CheckpointError('parameter policy is empty: give a shipped policy name, a '
                              'policy or checkpoint file, a run directory or a model name')
    path = Path(policy)
    checkpoint = path / 'checkpoint.pt' if path.is_dir() else path
    try:
        actor, metadata = load_policy(policy)
        return actor, f'policy {policy} ({actor.model_name})', metadata
    except CheckpointError as error:
        if checkpoint.is_file() and not (path / 'policy.pt').is_file():
            state = load_file(checkpoint, CHECKPOINT_FORMAT)
            config = state['config']
            actor, _ = build_actor_critic(config['model'], **model_options(config))
            load_weights(actor, state['learner']['actor'], str(checkpoint))
            actor.eval()
            return actor, f'checkpoint {checkpoint} ({config["model"]})', {}
        try:
            parse_model_name(policy)
        except ConfigError:
            raise error from None
    if not allow_untrained:
        raise untrained_error(policy)
    actor, _ = build_actor_critic(policy, **model_options(options or {}),
                                  generator=torch.Generator().manual_seed(seed))
    actor.eval()
    return actor, f'model {policy} with fresh, untrained weights (seed {seed})', {}


class Agent:
    """Features, policy, noise and watchdog of agent_node, free of any middleware."""

    def __init__(self, actor: torch.nn.Module, features: FeatureConfig, cmd_type: str = 'twist',
                 lockstep: bool = False, watchdog_timeout_s: float = 0.5,
                 exploration_noise: float = 0.0, seed: int = 0, warn=None,
                 accept_weights: bool = False, max_linear_mps: float = 0.0,
                 max_angular_radps: float = 0.0) -> None:
        if cmd_type not in CMD_TYPES:
            raise ConfigError(f'cmd_type {cmd_type!r} is not one of {list(CMD_TYPES)}')
        self.actor = actor
        self.features = features
        self.drive = features.drive
        self.cmd_type = cmd_type
        self.lockstep = lockstep
        self.watchdog_timeout_s = watchdog_timeout_s
        self.exploration_noise = exploration_noise
        self.generator = torch.Generator().manual_seed(seed)
        self.warn = warn or (lambda message: None)
        self.throttle = Throttle(1.0)
        self.stale_throttle = Throttle(10.0)  # lockstep: a paused sim is stale too
        self.weights_throttle = Throttle(WEIGHTS_WARN_PERIOD_S)
        self.accept_weights = accept_weights
        self.weights_taken = self.weights_refused = 0
        self.n_weights = sum(p.numel() for p in actor.parameters())
        low = (actor.action_bias - actor.action_scale).float()
        high = (actor.action_bias + actor.action_scale).float()
        self.action_low = torch.maximum(low, torch.tensor(self.drive.wheel_speed_min_radps))
        self.action_high = torch.minimum(high, torch.tensor(self.drive.wheel_speed_max_radps))
        self.max_linear_mps, self.max_angular_radps = max_linear_mps, max_angular_radps
        self.warned = set()  # one-time warnings given (short range, limits)
        self.scan = self.odom = None
        self.scan_rx_s = self.odom_rx_s = -math.inf
        self.answered_stamp_ns = None
        self.last_command = None
        self.zero_sent = False
        self.commands = 0

    # -- inputs -------------------------------------------------------------------------

    def on_scan(self, msg, now_s: float, now_ns: int):
        """Store a scan; in lockstep, return the command if it completes an observation."""
        self.scan, self.scan_rx_s, self.zero_sent = msg, now_s, False
        range_max = getattr(msg, 'range_max', 0.0)
        if 0.0 < range_max < self.features.max_range_m and self.warn_once('range'):
            self.warn(f'the LiDAR reports range_max {range_max:g} m, shorter than the '
                      f"{self.features.max_range_m:g} m the policy's features are scaled by: "
                      f'beyond {range_max:g} m it sees no return (feature 1.0), as in '
                      f'training; obstacles between them are not seen')
        if not self.lockstep:
            return None
        if self.answered_stamp_ns == transport.time_to_ns(msg.header.stamp):
            return self.last_command  # the sim resent an observation: same answer again
        return self._lockstep_answer(now_ns)

    def on_odom(self, msg, now_s: float, now_ns: int):
        """Store an odometry; in lockstep, return the command if it completes an observation."""
        self.odom, self.odom_rx_s, self.zero_sent = msg, now_s, False
        if not self.lockstep or self.answered_stamp_ns == transport.time_to_ns(msg.header.stamp):
            return None
        return self._lockstep_answer(now_ns)

    def on_weights(self, msg, sender: Callable[[], str] = lambda: 'unknown') -> bool:
        """
        Replace the actor's weights with a flat vector (``ddpg.flat_parameters`` order).

        :param msg: std_msgs/Float32MultiArray
        :param sender: returns who published it (for the log)
        :return: whether the weights were taken (refusals are counted and logged rarely)
        """
        if not self.accept_weights:
            return self._refuse_weights('accept_policy_weights is false', sender)
        if len(msg.data) != self.n_weights:  # before any copy: it may be huge
            return self._refuse_weights(f'{len(msg.data)} values, the actor '
                                        f'{getattr(self.actor, "model_name", "?")} has '
                                        f'{self.n_weights}', sender)
        flat = np.asarray(msg.data, dtype=np.float32)
        if not np.isfinite(flat).all():
            return self._refuse_weights('NaN or inf among the values', sender)
        load_flat_parameters(self.actor, torch.from_numpy(flat))
        self.weights_taken += 1
        return True

    def _refuse_weights(self, reason: str, sender: Callable[[], str]) -> bool:
        self.weights_refused += 1
        if self.weights_throttle('weights'):
            self.warn(f'refused policy_weights from {sender()}: {reason} '
                      f'({self.weights_refused} refused so far)')
        return False

    def _lockstep_answer(self, now_ns: int):
        if self.scan is None or self.odom is None:
            return None
        stamp = transport.time_to_ns(self.scan.header.stamp)
        if stamp != transport.time_to_ns(self.odom.header.stamp):
            return None
        self.answered_stamp_ns = stamp
        self.last_command = self.act(now_ns, stamp)
        return self.last_command

    # -- outputs ------------------------------------------------------------------------

    def stale(self, now_s: float) -> bool:
        """Whether scan or odom is older than the watchdog timeout (or missing)."""
        return (now_s - self.scan_rx_s > self.watchdog_timeout_s
                or now_s - self.odom_rx_s > self.watchdog_timeout_s)

    def tick(self, now_s: float, now_ns: int):
        """Free-running control tick: the policy's command, or zero when stale."""
        if self.stale(now_s):
            self.zero_sent = True
            return self.command(0.0, 0.0, now_ns)
        return self.act(now_ns, now_ns)

    def watchdog(self, now_s: float, now_ns: int):
        """Return a zero command once when the sensors go stale (between control ticks)."""
        if self.zero_sent or self.scan is None and self.odom is None or not self.stale(now_s):
            return None
        self.zero_sent = True
        if self.stale_throttle('stale'):
            self.warn(f'scan or odom older than {self.watchdog_timeout_s} s: zero command')
        return self.command(0.0, 0.0, now_ns)

    def act(self, now_ns: int, stamp: int):
        """
        Return the policy's command for the latest scan and odom (zero for unusable input).

        :param now_ns: the node's clock (ns), used when no observation stamp applies
        :param stamp: the stamp to put on a TwistStamped
        :return: the command message
        """
        try:
            obs = observation_from_messages(self.scan, self.odom, self.features)
        except (ValueError, AttributeError) as error:
            if self.throttle('observation'):
                self.warn(f'unusable observation, zero command: {error}')
            return self.command(0.0, 0.0, stamp)
        left, right = self.policy_action(obs)
        if not (math.isfinite(left) and math.isfinite(right)):
            if self.throttle('action'):
                self.warn('the policy returned NaN, zero command')
            return self.command(0.0, 0.0, stamp)
        return self.command(left, right, stamp)

    def policy_action(self, obs: np.ndarray) -> tuple[float, float]:
        """Wheel speeds (rad/s) of the actor for one observation, plus exploration noise."""
        with torch.no_grad():
            action = self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0]
            if self.exploration_noise > 0.0:
                noise = torch.randn(action.shape, generator=self.generator, dtype=action.dtype)
                action = action + noise * self.exploration_noise
            action = torch.minimum(torch.maximum(action, self.action_low), self.action_high)
        return float(action[0]), float(action[1])

    def warn_once(self, key: str) -> bool:
        """Return True the first time ``key`` is asked for (a warning to give once)."""
        first = key not in self.warned
        self.warned.add(key)
        return first

    def limited(self, linear_mps: float, angular_radps: float) -> tuple[float, float]:
        """Scale a command down to the robot's limits, keeping its curvature; warn once."""
        scale = 1.0
        if self.max_linear_mps > 0.0 and abs(linear_mps) > self.max_linear_mps:
            scale = self.max_linear_mps / abs(linear_mps)
        if self.max_angular_radps > 0.0 and abs(angular_radps) * scale > self.max_angular_radps:
            scale = self.max_angular_radps / abs(angular_radps)
        if scale < 1.0 and self.warn_once('limits'):
            self.warn(f'the policy asked for {linear_mps:.3f} m/s, {angular_radps:.3f} rad/s, '
                      f'beyond the limits ({self.max_linear_mps:g} m/s, '
                      f'{self.max_angular_radps:g} rad/s): commands are scaled down to them '
                      f'(logged once)')
        return linear_mps * scale, angular_radps * scale

    def command(self, left_radps: float, right_radps: float, stamp: int):
        """Build the Twist / TwistStamped message for wheel speeds, within the limits."""
        linear_mps, angular_radps = self.limited(*wheels_to_twist(
            left_radps, right_radps, self.drive.wheel_radius_m, self.drive.wheel_separation_m))
        twist = msgs.Twist()
        twist.linear.x, twist.angular.z = linear_mps, angular_radps
        self.commands += 1
        if self.cmd_type == 'twist':
            return twist
        stamped = msgs.TwistStamped(twist=twist)
        stamped.header.stamp, stamped.header.frame_id = transport.ns_to_time(stamp), 'base_link'
        return stamped


class AgentNode(transport.Node):
    """The ROS shell around :class:`Agent`."""

    def __init__(self) -> None:
        super().__init__('agent_node')
        values = declare_parameters(self, PARAMETERS)
        torch.set_num_threads(values['threads'])
        options = {name: values[name] for name in MODEL_OPTIONS}
        actor, description, metadata = load_actor(values['policy'], values['seed'], options,
                                                  values['allow_untrained'])
        max_range_m = metadata.get('max_range_m', FeatureConfig.max_range_m)
        if values['max_range_override_m'] > 0.0:
            self.get_logger().warn(
                f"max_range_override_m {values['max_range_override_m']:g} m replaces the "
                f"policy's {max_range_m:g} m: its features are scaled otherwise than in "
                f'training')
            max_range_m = values['max_range_override_m']
        features = FeatureConfig(max_range_m=max_range_m,
                                 lidar_angles_rad=tuple(values['lidar_angles_rad']),
                                 drive=drive_from(values))
        cmd_type, lockstep = values['cmd_type'], values['lockstep']
        self.agent = Agent(actor, features, cmd_type, lockstep, values['watchdog_timeout_s'],
                           values['exploration_noise'], values['seed'],
                           warn=self.get_logger().warn,
                           accept_weights=values['accept_policy_weights'],
                           max_linear_mps=values['max_linear_mps'],
                           max_angular_radps=values['max_angular_radps'])
        on_live_change(self, {
            'exploration_noise': lambda value: setattr(self.agent, 'exploration_noise', value),
            'watchdog_timeout_s': lambda value: setattr(self.agent, 'watchdog_timeout_s',
                                                        value)})

        msg_type = msgs.TwistStamped if cmd_type == 'twist_stamped' else msgs.Twist
        self.cmd_pub = self.create_publisher(msg_type, 'cmd_vel', transport.RELIABLE_QOS)
        self.create_subscription(msgs.LaserScan, 'scan', self.scan_callback,
                                 transport.SENSOR_QOS)
        # Free-running: best effort matches reliable and best-effort odometry drivers alike.
        # Lockstep: reliable, so that no observation of a reproducible run is lost.
        self.create_subscription(msgs.Odometry, 'odom', self.odom_callback,
                                 transport.RELIABLE_QOS if lockstep else transport.SENSOR_QOS)
        self.subscribe_weights()

        rate_hz = values['rate_hz']
        if not lockstep:
            self.create_timer(1.0 / rate_hz, self.control_callback)
        self.create_timer(min(WATCHDOG_TICK_S, values['watchdog_timeout_s'] / 4.0),
                          self.watchdog_callback)
        self.get_logger().info(f'{description}, {"lockstep" if lockstep else f"{rate_hz} Hz"}, '
                               f'cmd_type {cmd_type}, exploration noise '
                               f'{values["exploration_noise"]}, policy_weights '
                               f'{"accepted" if values["accept_policy_weights"] else "refused"}')

    def subscribe_weights(self) -> None:
        """Listen on ``policy_weights`` (trainer_node's learner); refused unless enabled."""
        # Subscribed even when refused: an operator learns that someone sends weights.
        self.create_subscription(msgs.Float32MultiArray, 'policy_weights', self.weights_callback,
                                 transport.RELIABLE_QOS, with_sender=True,
                                 max_bytes=16 + 4 * self.agent.n_weights + WEIGHTS_LAYOUT_BYTES)

    def now(self) -> tuple[float, int]:
        """Return (monotonic s, stamp ns): the node's clock, or wall time in lockstep."""
        # In lockstep a stamp of the node's clock under use_sim_time would be the pending
        # observation's, and a watchdog zero would answer it; wall time answers none.
        stamp_ns = time.time_ns() if self.agent.lockstep else self.get_clock().now().nanoseconds
        return time.monotonic(), stamp_ns

    def publish(self, command) -> None:
        if command is not None:
            self.cmd_pub.publish(command)

    def scan_callback(self, msg) -> None:
        self.publish(self.agent.on_scan(msg, *self.now()))

    def odom_callback(self, msg) -> None:
        self.publish(self.agent.on_odom(msg, *self.now()))

    def weights_callback(self, msg, sender: Callable[[], str]) -> None:
        if self.agent.on_weights(msg, sender):
            self.get_logger().info(f'policy weights update {self.agent.weights_taken} '
                                   f'({self.agent.n_weights} values) from {sender()}')

    def control_callback(self) -> None:
        self.publish(self.agent.tick(*self.now()))

    def watchdog_callback(self) -> None:
        self.publish(self.agent.watchdog(*self.now()))

    def destroy_node(self) -> None:
        """Stop the robot: a zero command, acknowledged if possible, then close."""
        try:
            self.cmd_pub.publish(self.agent.command(0.0, 0.0, self.now()[1]))
            transport.wait_for_acks(self.cmd_pub, SHUTDOWN_ACK_S)
        finally:
            super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(AgentNode, args)


if __name__ == '__main__':
    main()

# SPDX-License-Identifier: Apache-2.0
"""
trainer_node: DDPG over topics, with sim_node and agent_node in lockstep.

Data flow (``launch/train.launch.py``)::

    sim_node --scan, odom, collision, /clock--> agent_node, trainer_node
    agent_node --cmd_vel (TwistStamped: policy + exploration noise)--> trainer_node
    trainer_node --trainer/cmd_vel (TwistStamped) or initialpose--> sim_node
    trainer_node --policy_weights--> agent_node

The trainer is the only node that answers sim_node's observations (sim_node runs with
``cmd_type: twist_stamped`` and ``-r cmd_vel:=/trainer/cmd_vel``; agent_node with
``lockstep: true``, ``cmd_type: twist_stamped``), which makes
episode ends race-free: for each observation ``S`` it sends exactly one answer, stamped
``S`` (see the lockstep protocol in :mod:`sim_node.node`):

1. Collect observation ``S``: ``scan`` and ``odom`` stamped ``S`` and the first
   ``collision`` received after the trainer's previous answer (sim_node publishes one
   ``collision`` per new observation and never resends it, so this pairing is exact).
2. If an action was pending, the transition (s, a, r, s', terminated) is computed with
   :class:`qrl_nav.mdp.episode.EpisodeTracker`, i.e. ``features.observation`` and
   ``reward.step_reward`` by ``MazeEnv.step``'s rules, stored in the replay buffer, and
   one DDPG update runs after ``learning_starts`` (the in-process ``Trainer``'s schedule);
   weights go out on ``policy_weights`` every ``publish_weights_every`` updates and at
   every episode start.
3. Episode over (goal, collision, or ``max_episode_steps``): answer ``S`` with an
   ``initialpose`` at the maze start; agent_node's command for the dead episode is simply
   never forwarded. Otherwise wait for agent_node's command stamped ``S`` and forward it:
   before ``learning_starts`` replaced by uniform random wheel speeds from the trainer's
   own ``seed + 1`` generator (as ``Trainer._action``), afterwards agent_node's policy
   action with its exploration noise. The stored action is the wheel pair sim_node will
   apply (kinematics, clip, float32: :func:`qrl_nav.mdp.episode.twist_command`).
4. A resent observation (same stamp) gets the same answer again; sim_node drops it if it
   already applied one. At start-up (and after ``answer_timeout_s`` without progress
   while resetting) the trainer answers the latest observation it has seen with a reset.

With ``learn: false`` the node only runs episodes (evaluation, the demo): it forwards
agent_node's commands unchanged, resets at episode ends, records the bag and
``episodes.csv``, sends no weights, and stops after ``episodes`` episodes (0: after
``steps`` steps), writing ``summary.json`` with successes, mean return and steps.

Checkpoints (``output_dir/checkpoint.pt``, written atomically at episode ends every
``checkpoint_every`` steps) hold the learner, buffer, RNG states and counters; a trainer
started on a directory with a checkpoint resumes from it with a fresh episode. Every
message received or sent is recorded to a rosbag2 MCAP bag ``output_dir/bag_<n>``.
Transitions match the in-process environment for the same actions; the action sequence
itself after ``learning_starts`` depends on when agent_node receives new weights.
"""

import array
import csv
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import torch
import yaml

from qrl_nav import transport
from qrl_nav.errors import CheckpointError
from qrl_nav.learner.checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    atomic_save,
    load_file,
    model_options,
    save_policy,
)
from qrl_nav.learner.ddpg import DDPGConfig, flat_parameters
from qrl_nav.learner.replay import ReplayBuffer
from qrl_nav.learner.trainer import EPISODE_FIELDS, TrainConfig, build_learner, machine_description
from qrl_nav.mdp.episode import EpisodeTracker, Observation
from qrl_nav.mdp.features import FeatureConfig, observation_from_messages, odom_pose
from qrl_nav.mdp.kinematics import DiffDrive, twist_command, wheels_to_twist
from qrl_nav.mdp.reward import RewardConfig
from qrl_nav.nodes.common import Throttle, declare_drive_parameters
from qrl_nav.transport import msgs
from sim_node.mazes import load_maze

COMMAND_TOPIC = 'trainer/cmd_vel'
START_SETTLE_S = 0.3
_KEEP_STAMPS = 8


class TrainingDone(Exception):
    """Raised from a callback when the step budget is spent (ends ``spin`` cleanly)."""


class TopicTrainer:
    """The trainer's learning and lockstep protocol, free of any middleware."""

    def __init__(self, config: TrainConfig, out_dir: str | Path, features: FeatureConfig,
                 publish_weights_every: int = 10, answer_timeout_s: float = 3.0,
                 log=None, learn: bool = True, max_episodes: int = 0) -> None:
        self.config = config
        self.learn = learn
        self.max_episodes = int(max_episodes)
        self.results: list[dict] = []
        self.out_dir = Path(out_dir)
        self.features = features
        self.drive: DiffDrive = features.drive
        self.publish_weights_every = max(1, int(publish_weights_every))
        self.answer_timeout_s = answer_timeout_s
        self.log = log or (lambda message: None)
        torch.set_num_threads(config.threads)
        torch.manual_seed(config.seed)
        self.maze = load_maze(config.maze)
        self.tracker = EpisodeTracker(self.maze.goal_xy, self.maze.goal_radius_m,
                                      config.max_episode_steps,
                                      RewardConfig(variant=config.reward_variant))
        self.learner = build_learner(config)
        self.buffer = ReplayBuffer(config.ddpg.buffer_size)
        self.sample_rng = np.random.default_rng(config.seed)
        self.action_rng = np.random.default_rng(config.seed + 1)
        self.global_step = 0
        self.episode = 0
        self.wall_s = 0.0
        self.recent: list = []
        self.losses: dict = {}
        self.episode_return = 0.0
        # Protocol state.
        self.state = 'start'  # 'start' | 'reset' | 'act' | 'step' | 'done'
        self.scans: dict[int, object] = {}
        self.odoms: dict[int, object] = {}
        self.proposals: dict[int, object] = {}
        self.collision: bool | None = None  # first /collision after our last answer
        self.latest_stamp_ns: int | None = None
        self.completed_stamp_ns = -1
        self.answer: dict = {}
        self.answered_stamp_ns: int | None = None
        self.pending_action: np.ndarray | None = None
        self.first_scan_s: float | None = None
        self.progress_s = time.monotonic()
        self.started_s = time.monotonic()
        self.warn_throttle = Throttle(10.0)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if learn and (self.out_dir / 'checkpoint.pt').exists():
            self.load_checkpoint()
        (self.out_dir / 'config.yaml').write_text(yaml.safe_dump(config.to_dict(),
                                                                sort_keys=False))

    # -- inputs -------------------------------------------------------------------------

    def on_scan(self, msg, now_s: float) -> dict:
        stamp = transport.time_to_ns(msg.header.stamp)
        if stamp == self.completed_stamp_ns or stamp == self.answered_stamp_ns:
            # A resent observation: answer it again (if answered; sim_node drops repeats).
            return self.answer if stamp == self.answered_stamp_ns else {}
        self.first_scan_s = self.first_scan_s or now_s
        self.scans[stamp] = msg
        return self._observe(stamp, now_s)

    def on_odom(self, msg, now_s: float) -> dict:
        stamp = transport.time_to_ns(msg.header.stamp)
        if stamp == self.completed_stamp_ns or stamp == self.answered_stamp_ns:
            return {}
        self.odoms[stamp] = msg
        return self._observe(stamp, now_s)

    def on_collision(self, msg, now_s: float) -> dict:
        if self.collision is None:
            self.collision = bool(msg.data)
        return self._observe(self.latest_stamp_ns, now_s)

    def on_proposal(self, msg, now_s: float) -> dict:
        """Take agent_node's command for an observation (TwistStamped)."""
        self.proposals[transport.time_to_ns(msg.header.stamp)] = msg
        _trim(self.proposals)
        return self._maybe_act(now_s)

    def tick(self, now_s: float) -> dict:
        """Start-up and recovery: answer the latest observation with a reset when stuck."""
        if self.state == 'start':
            if self.first_scan_s is not None and now_s - self.first_scan_s >= START_SETTLE_S:
                return self._send_reset(self.latest_stamp_ns, now_s)
        elif (self.state == 'act' and now_s - self.progress_s > self.answer_timeout_s
              and self.warn_throttle('agent')):
            self.log(f'no command from agent_node for the observation at '
                     f'{self.completed_stamp_ns / 1e9:.3f} s; is it running with lockstep:=true '
                     f'cmd_type:=twist_stamped?')
        elif (self.state == 'reset' and now_s - self.progress_s > self.answer_timeout_s
              and self.latest_stamp_ns is not None
              and self.latest_stamp_ns != self.answered_stamp_ns):
            self.log(f'no observation after the reset; resetting again at '
                     f'{self.latest_stamp_ns / 1e9:.3f} s')
            return self._send_reset(self.latest_stamp_ns, now_s)
        return {}

    # -- protocol -----------------------------------------------------------------------

    def _observe(self, stamp: int | None, now_s: float) -> dict:
        if stamp is None:
            return {}
        if self.latest_stamp_ns is None or stamp > self.latest_stamp_ns:
            self.latest_stamp_ns = stamp
        _trim(self.scans)
        _trim(self.odoms)
        # Only the successor of the observation last answered completes (stamps grow).
        if (self.state in ('start', 'done') or stamp <= self.completed_stamp_ns
                or (self.answered_stamp_ns is not None and stamp <= self.answered_stamp_ns)
                or stamp not in self.scans or stamp not in self.odoms
                or self.collision is None):
            return {}
        scan, odom = self.scans.pop(stamp), self.odoms.pop(stamp)
        collided, self.collision = self.collision, None
        self.completed_stamp_ns = stamp
        self.progress_s = now_s
        try:
            features = observation_from_messages(scan, odom, self.features)
            pose = odom_pose(odom)
        except ValueError as error:
            self.log(f'unusable observation at {stamp / 1e9:.3f} s ({error}); resetting')
            self.pending_action = None
            return self._send_reset(stamp, now_s)
        observation = Observation(stamp, features, pose, collided)
        if self.state == 'reset':
            self.tracker.start(observation)
            self.episode_return = 0.0
            self.state = 'act'
            return (self._weights_message() if self.learn else {}) | self._maybe_act(now_s)
        if self.state == 'act':
            # A new observation before our answer: another node answers sim_node too.
            self.log(f'observation at {stamp / 1e9:.3f} s was not asked for: another node '
                     'commands sim_node (remap its cmd_vel to /trainer/cmd_vel); resetting')
            return self._send_reset(stamp, now_s)
        out = self._learn(self.tracker.step(self.pending_action, observation), now_s)
        if self.state == 'done':
            return out
        if self.state == 'reset':
            return out | self._send_reset(stamp, now_s)
        self.state = 'act'
        return out | self._maybe_act(now_s)

    def _maybe_act(self, now_s: float) -> dict:
        stamp = self.completed_stamp_ns
        if self.state != 'act' or stamp not in self.proposals:
            return {}
        twist = self.proposals.pop(stamp).twist
        if self.learn and self.global_step < self.config.ddpg.learning_starts:
            low, high = self.drive.wheel_speed_min_radps, self.drive.wheel_speed_max_radps
            left, right = self.action_rng.uniform(low, high, size=2).astype(np.float32)
            linear_mps, angular_radps = wheels_to_twist(
                float(left), float(right), self.drive.wheel_radius_m,
                self.drive.wheel_separation_m)
        else:
            linear_mps, angular_radps = twist.linear.x, twist.angular.z
        wheels = twist_command(linear_mps, angular_radps, self.drive)
        if wheels is None:
            wheels = (0.0, 0.0)
            linear_mps = angular_radps = 0.0
        self.pending_action = np.array(wheels, dtype=np.float32)
        command = msgs.TwistStamped()
        command.header.stamp, command.header.frame_id = transport.ns_to_time(stamp), 'base_link'
        command.twist.linear.x, command.twist.angular.z = linear_mps, angular_radps
        self.state = 'step'
        return self._answer({'command': command}, stamp, now_s)

    def _send_reset(self, stamp: int | None, now_s: float) -> dict:
        if stamp is None:
            return {}
        pose = msgs.PoseWithCovarianceStamped()
        pose.header.stamp, pose.header.frame_id = transport.ns_to_time(stamp), 'odom'
        pose.pose.pose.position.x, pose.pose.pose.position.y = map(float, self.maze.start_xy)
        yaw = float(self.maze.start_yaw)
        pose.pose.pose.orientation.z = math.sin(yaw / 2.0)
        pose.pose.pose.orientation.w = math.cos(yaw / 2.0)
        self.state = 'reset'
        self.pending_action = None
        return self._answer({'initialpose': pose}, stamp, now_s)

    def _answer(self, messages: dict, stamp: int, now_s: float) -> dict:
        self.answer, self.answered_stamp_ns = messages, stamp
        self.collision = None
        self.progress_s = now_s
        return messages

    def _weights_message(self) -> dict:
        flat = flat_parameters(self.learner.actor).numpy().astype(np.float32)
        # array('f'): rclpy takes it without checking every value, the DDS backend lists it.
        return {'policy_weights': msgs.Float32MultiArray(data=array.array('f', flat.tobytes()))}

    # -- learning -----------------------------------------------------------------------

    def _learn(self, transition, now_s: float) -> dict:
        config = self.config
        self.buffer.add(transition.obs, transition.next_obs, transition.action,
                        transition.reward, transition.terminated)
        self.global_step += 1
        self.episode_return += transition.reward
        out = {}
        if self.learn and self.global_step > config.ddpg.learning_starts:
            batch = self.buffer.sample(config.ddpg.batch_size, self.sample_rng)
            self.losses.update(self.learner.update(batch))
            if self.learner.updates % self.publish_weights_every == 0:
                out = self._weights_message()
        done = self.global_step >= config.steps
        if transition.terminated or transition.truncated:
            self._end_episode(transition)
            self.state = 'reset'
            done = done or 0 < self.max_episodes <= self.episode
        if done:
            self.finish()
        return out

    def _end_episode(self, transition) -> None:
        self.episode += 1
        self.wall_s += time.monotonic() - self.started_s
        self.started_s = time.monotonic()
        row = {'episode': self.episode, 'global_step': self.global_step,
               'return': round(self.episode_return, 4), 'steps': self.tracker.steps,
               'success': int(transition.success), 'collision': int(transition.collision),
               'qf1_loss': _fmt(self.losses.get('losses/qf1_loss')),
               'actor_loss': _fmt(self.losses.get('losses/actor_loss')),
               'qf1_values': _fmt(self.losses.get('losses/qf1_values')),
               'wall_s': round(self.wall_s, 2)}
        path = self.out_dir / 'episodes.csv'
        new = not path.exists()
        with open(path, 'a', newline='') as handle:
            writer = csv.DictWriter(handle, fieldnames=EPISODE_FIELDS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        self.recent = (self.recent + [(self.episode_return, bool(transition.success))])[-20:]
        self.results.append({'return': row['return'], 'steps': row['steps'],
                             'success': bool(transition.success),
                             'collision': bool(transition.collision)})
        self.log(f'episode {self.episode}: return {self.episode_return:.2f}, '
                 f'{self.tracker.steps} steps, success {transition.success}, '
                 f'step {self.global_step}/{self.config.steps}')
        every = self.config.checkpoint_every
        if self.learn and (self.global_step // every
                           > (self.global_step - self.tracker.steps) // every):
            self.save_checkpoint()

    def finish(self) -> None:
        """Write the checkpoint, policy (learning) and summary; stop answering."""
        self.state = 'done'
        self.wall_s += time.monotonic() - self.started_s
        self.started_s = time.monotonic()
        config = self.config
        if self.learn:
            self.save_checkpoint()
            save_policy(self.out_dir / 'policy.pt', self.learner.actor,
                        **model_options(config.to_dict()), maze=config.maze,
                        seed=config.seed, steps=self.global_step,
                        action_low=self.drive.wheel_speed_min_radps,
                        action_high=self.drive.wheel_speed_max_radps)
        successes = [r for r in self.results if r['success']]
        summary = {'model': config.model if self.learn else None, 'maze': config.maze,
                   'seed': config.seed, 'steps': self.global_step, 'episodes': self.episode,
                   'successes': len(successes),
                   'reward_mean': (round(float(np.mean([r['return'] for r in self.results])),
                                         4) if self.results else None),
                   'steps_mean': (round(float(np.mean([r['steps'] for r in successes])), 2)
                                  if successes else None),
                   'wall_s': round(self.wall_s, 1),
                   'steps_per_s': round(self.global_step / max(self.wall_s, 1e-9), 1),
                   'mode': 'topics (trainer_node, ' + ('learning' if self.learn
                                                      else 'episodes only') + ')',
                   'machine': machine_description(), 'episodes_detail': self.results}
        (self.out_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')

    # -- checkpoints --------------------------------------------------------------------

    def save_checkpoint(self) -> None:
        """Everything to resume: learner, buffer, RNGs, counters (at an episode end)."""
        atomic_save({
            'format': CHECKPOINT_FORMAT, 'version': FORMAT_VERSION, 'source': 'trainer_node',
            'config': self.config.to_dict(), 'model_name': self.config.model,
            'learner': self.learner.state_dict(), 'buffer': self.buffer.state_dict(),
            'sample_rng': self.sample_rng.bit_generator.state,
            'action_rng': self.action_rng.bit_generator.state,
            'torch_rng': torch.get_rng_state(), 'global_step': self.global_step,
            'episode': self.episode, 'wall_s': self.wall_s, 'recent': self.recent,
        }, self.out_dir / 'checkpoint.pt')

    def load_checkpoint(self) -> None:
        path = self.out_dir / 'checkpoint.pt'
        state = load_file(path, CHECKPOINT_FORMAT)
        saved = TrainConfig.from_dict(state['config'])
        for key in ('model', 'maze', 'seed', 'feature_scaling', 'circuit_actor_output'):
            if getattr(saved, key) != getattr(self.config, key):
                raise CheckpointError(f'{path}: run has {key}={getattr(saved, key)!r}, the '
                                      f'node was started with {getattr(self.config, key)!r}')
        if state['global_step'] >= self.config.steps:
            raise CheckpointError(f'{path}: run is finished ({state["global_step"]} of '
                                  f'{self.config.steps} steps); raise the steps parameter')
        self.learner.load_state_dict(state['learner'])
        self.buffer.load_state_dict(state['buffer'])
        self.sample_rng.bit_generator.state = state['sample_rng']
        self.action_rng.bit_generator.state = state['action_rng']
        torch.set_rng_state(state['torch_rng'])
        self.global_step, self.episode = state['global_step'], state['episode']
        self.wall_s, self.recent = state['wall_s'], state['recent']
        _truncate_log(self.out_dir / 'episodes.csv', self.episode)
        self.log(f'resuming {self.out_dir} at step {self.global_step}, episode {self.episode}')


def _trim(by_stamp: dict) -> None:
    """
    Keep only the last few entries received (old, unused ones are dropped).

    By arrival, not by stamp: agent_node's watchdog stamps its zero commands with its own
    clock, far ahead of sim time, and must not crowd out the commands that count.
    """
    while len(by_stamp) > _KEEP_STAMPS:
        del by_stamp[next(iter(by_stamp))]


def _fmt(value: float | None) -> str:
    return '' if value is None else f'{value:.6g}'


def _truncate_log(path: Path, episodes: int) -> None:
    if path.exists():
        lines = path.read_text().splitlines(keepends=True)
        path.write_text(''.join(lines[:1 + episodes]))


def _next_bag_path(out_dir: Path) -> Path:
    index = 0
    while (out_dir / f'bag_{index}').exists():
        index += 1
    return out_dir / f'bag_{index}'


# Topic -> (message class name, QoS) for the bag; own outputs are written as they are sent.
BAG_TOPICS = {
    '/scan': ('LaserScan', 'sensor'), '/odom': ('Odometry', 'sensor'),
    '/collision': ('Bool', 'reliable'), '/clock': ('Clock', 'reliable'),
    '/tf': ('TFMessage', 'reliable'), '/cmd_vel': ('TwistStamped', 'reliable'),
    '/' + COMMAND_TOPIC: ('TwistStamped', 'reliable'),
    '/initialpose': ('PoseWithCovarianceStamped', 'reliable'),
    '/policy_weights': ('Float32MultiArray', 'reliable'),
}
_OUTPUT_TOPICS = {'command': '/' + COMMAND_TOPIC, 'initialpose': '/initialpose',
                  'policy_weights': '/policy_weights'}


class TrainerNode(transport.Node):
    """The ROS shell around :class:`TopicTrainer`."""

    def __init__(self) -> None:
        super().__init__('trainer_node')
        defaults, ddpg_defaults = TrainConfig(), DDPGConfig()
        values = {name: self.declare_parameter(name, getattr(defaults, name)).value
                  for name in ('model', 'maze', 'seed', 'steps', 'checkpoint_every',
                               'feature_scaling', 'circuit_actor_output', 'reward_variant',
                               'max_episode_steps',
                               'threads')}
        values['ddpg'] = {name: self.declare_parameter(f'ddpg.{name}', value).value
                          for name, value in ddpg_defaults.to_dict().items()}
        out_dir = Path(self.declare_parameter('output_dir', 'runs/trainer_node').value)
        max_range_m = self.declare_parameter('max_range_m', FeatureConfig.max_range_m).value
        publish_weights_every = self.declare_parameter('publish_weights_every', 10).value
        answer_timeout_s = self.declare_parameter('answer_timeout_s', 3.0).value
        record_bag = self.declare_parameter('record_bag', True).value
        learn = self.declare_parameter('learn', True).value
        episodes = self.declare_parameter('episodes', 0).value
        drive = declare_drive_parameters(self)
        self.trainer = TopicTrainer(TrainConfig.from_dict(values), out_dir,
                                    FeatureConfig(max_range_m=max_range_m, drive=drive),
                                    publish_weights_every, answer_timeout_s,
                                    log=self.get_logger().info, learn=learn,
                                    max_episodes=episodes)
        self.bag = self._open_bag(out_dir) if record_bag else None

        sensor_qos, reliable_qos = transport.SENSOR_QOS, transport.RELIABLE_QOS
        self.pubs = {
            'command': self.create_publisher(msgs.TwistStamped, COMMAND_TOPIC, reliable_qos),
            'initialpose': self.create_publisher(msgs.PoseWithCovarianceStamped, 'initialpose',
                                                 reliable_qos),
            'policy_weights': self.create_publisher(msgs.Float32MultiArray, 'policy_weights',
                                                    reliable_qos),
        }
        # collision first: within one batch of samples it is handled before scan and odom.
        self.create_subscription(msgs.Bool, 'collision', self.collision_callback, reliable_qos)
        self.create_subscription(msgs.LaserScan, 'scan', self.scan_callback, sensor_qos)
        self.create_subscription(msgs.Odometry, 'odom', self.odom_callback, sensor_qos)
        self.create_subscription(msgs.TwistStamped, 'cmd_vel', self.proposal_callback,
                                 reliable_qos)
        self.create_subscription(msgs.Clock, '/clock', self.record('/clock'), reliable_qos)
        self.create_subscription(msgs.TFMessage, '/tf', self.record('/tf'), reliable_qos)

        self.create_timer(0.1, self.tick_callback)
        config = self.trainer.config
        self.get_logger().info(
            f'training {config.model} on {config.maze} for {config.steps} steps -> {out_dir}'
            if learn else f'running {episodes or "unlimited"} episodes on {config.maze} -> '
                          f'{out_dir}')

    def _open_bag(self, out_dir: Path):
        from qrl_nav.bag import BagWriter

        bag = BagWriter(_next_bag_path(out_dir), custom_data={
            'qrl_nav.maze': self.trainer.config.maze, 'qrl_nav.model': self.trainer.config.model})
        for topic, (type_name, qos) in BAG_TOPICS.items():
            bag.add_topic(topic, getattr(msgs, type_name), qos)
        return bag

    def record(self, topic: str):
        def callback(msg) -> None:
            if self.bag is not None:
                self.bag.write(topic, msg, time.time_ns())
        return callback

    def publish(self, messages: dict) -> None:
        for key, msg in messages.items():
            self.pubs[key].publish(msg)
            self.record(_OUTPUT_TOPICS[key])(msg)
        if self.trainer.state == 'done':
            raise TrainingDone()

    def scan_callback(self, msg) -> None:
        self.record('/scan')(msg)
        self.publish(self.trainer.on_scan(msg, time.monotonic()))

    def odom_callback(self, msg) -> None:
        self.record('/odom')(msg)
        self.publish(self.trainer.on_odom(msg, time.monotonic()))

    def collision_callback(self, msg) -> None:
        self.record('/collision')(msg)
        self.publish(self.trainer.on_collision(msg, time.monotonic()))

    def proposal_callback(self, msg) -> None:
        self.record('/cmd_vel')(msg)
        self.publish(self.trainer.on_proposal(msg, time.monotonic()))

    def tick_callback(self) -> None:
        self.publish(self.trainer.tick(time.monotonic()))

    def destroy_node(self) -> None:
        if self.bag is not None:
            self.bag.close()
            self.bag = None
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    transport.init(args)
    node = TrainerNode()
    try:
        transport.spin(node)
    except (KeyboardInterrupt, transport.ExternalShutdownException, TrainingDone):
        pass
    finally:
        node.destroy_node()
        transport.try_shutdown()


# --------------------------------------------------------------------------- benchmark

def bench_lockstep(steps: int = 1000, model: str = 'c_7_7', scan_rays: int = 360,
                   maze: str = '3x3', max_episode_steps: int = 100,
                   timeout_s: float = 120.0) -> dict:
    """
    Measure lockstep steps per second over topics: sim_node and agent_node processes.

    Both run as subprocesses (started before this process creates its participant) on
    their own ROS_DOMAIN_ID and Discovery Tag with the loopback config. This process
    counts sim_node's ``/clock`` messages that advance by a control period (steps; resets
    advance by one physics tick and are not counted) and ends episodes like training does,
    with an ``initialpose`` (stamped zero) on collision or after ``max_episode_steps``, so
    the robot is not left pushing a wall, where a step stops at the first contact.

    :param steps: lockstep steps to time (after 20 warm-up steps)
    :param model: zoo model the agent runs (fresh weights)
    :param scan_rays: LiDAR rays per scan (sim_node casts them all every step)
    :param maze: maze name
    :param max_episode_steps: steps before a reset
    :param timeout_s: give up after this long
    :return: ``{'steps', 'resets', 'seconds', 'steps_per_s', 'cpu_ms_per_step' (per node
        process), 'steps_per_s_cpu_bound' (1 / the nodes' summed CPU time per step: in
        lockstep they take turns, so this is the rate on an otherwise idle machine, less
        the DDS latency), 'load_average', 'model', 'scan_rays', 'maze', 'machine'}``
    """
    env = dict(os.environ)
    env.pop('CYCLONEDDS_URI', None)
    env['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 50)
    env['QRL_NAV_DDS_TAG'] = f'qrl_nav_bench_lockstep_{os.getpid()}'
    env['QRL_NAV_TRANSPORT'] = 'dds'
    os.environ.update({key: env[key] for key in ('ROS_DOMAIN_ID', 'QRL_NAV_DDS_TAG',
                                                 'QRL_NAV_TRANSPORT')})
    os.environ.pop('CYCLONEDDS_URI', None)
    children = [
        subprocess.Popen([sys.executable, '-m', 'sim_node.node', '--ros-args',
                          '-p', 'lockstep:=true', '-p', 'cmd_type:=twist_stamped',
                          '-p', f'scan_rays:={scan_rays}', '-p', f'maze:={maze}'], env=env),
        subprocess.Popen([sys.executable, '-m', 'qrl_nav.nodes.agent_node', '--ros-args',
                          '-p', f'policy:={model}', '-p', 'lockstep:=true',
                          '-p', 'cmd_type:=twist_stamped'], env=env),
    ]
    transport.init([])
    node = transport.Node('bench_lockstep')
    reset_pub = node.create_publisher(msgs.PoseWithCovarianceStamped, 'initialpose',
                                      transport.RELIABLE_QOS)
    start_pose = msgs.PoseWithCovarianceStamped()
    maze_spec = load_maze(maze)
    start_pose.pose.pose.position.x, start_pose.pose.pose.position.y = map(
        float, maze_spec.start_xy)
    start_pose.pose.pose.orientation.z = math.sin(maze_spec.start_yaw / 2.0)
    start_pose.pose.pose.orientation.w = math.cos(maze_spec.start_yaw / 2.0)
    step_times: list[float] = []
    counts = {'episode_steps': 0, 'resets': 0, 'last_ns': None}

    def clock_callback(msg) -> None:
        now_ns = transport.time_to_ns(msg.clock)
        if counts['last_ns'] is not None and now_ns - counts['last_ns'] >= 100_000_000:
            step_times.append(time.perf_counter())
            counts['episode_steps'] += 1
            if counts['episode_steps'] >= max_episode_steps:
                reset()
        counts['last_ns'] = now_ns

    def reset() -> None:
        counts['episode_steps'] = 0
        counts['resets'] += 1
        reset_pub.publish(start_pose)

    node.create_subscription(msgs.Clock, '/clock', clock_callback, transport.RELIABLE_QOS)
    node.create_subscription(msgs.Bool, 'collision', lambda msg: msg.data and reset(),
                             transport.RELIABLE_QOS)
    cpu_start = None
    try:
        deadline = time.monotonic() + timeout_s
        while len(step_times) < steps + 21:
            if time.monotonic() > deadline or any(c.poll() is not None for c in children):
                raise RuntimeError(f'lockstep bench stalled after {len(step_times)} steps')
            if cpu_start is None and len(step_times) >= 21:
                cpu_start = [_cpu_seconds(child.pid) for child in children]
            transport.spin_once(node, 0.1)
        cpu_end = [_cpu_seconds(child.pid) for child in children]
    finally:
        node.destroy_node()
        for child in children:
            child.terminate()
        for child in children:
            try:
                child.wait(10)
            except subprocess.TimeoutExpired:
                child.kill()
    seconds = step_times[20 + steps] - step_times[20]
    cpu_ms = {name: round(1e3 * (end - start) / steps, 3) for name, start, end
              in zip(('sim_node', 'agent_node'), cpu_start, cpu_end)}
    return {'steps': steps, 'resets': counts['resets'], 'seconds': round(seconds, 3),
            'steps_per_s': round(steps / seconds, 1), 'cpu_ms_per_step': cpu_ms,
            'steps_per_s_cpu_bound': round(1e3 / max(sum(cpu_ms.values()), 1e-3), 1),
            'load_average': os.getloadavg()[0], 'model': model, 'scan_rays': scan_rays,
            'maze': maze, 'machine': machine_description()}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux ``/proc/<pid>/stat``)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


if __name__ == '__main__':
    main()

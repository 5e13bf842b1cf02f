# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The topic trainer: DDPG over topics, with sim_node and agent_node in lockstep.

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
   own ``seed + 1`` generator (as ``Trainer.action``), afterwards agent_node's policy
   action with its exploration noise. The stored action is the wheel pair sim_node will
   apply (kinematics, clip, float32: :func:`qrl_nav.mdp.kinematics.twist_command`).
4. A resent observation (same stamp) gets the same answer again; sim_node drops it if it
   already applied one. At start-up (and after ``answer_timeout_s`` without progress
   while resetting) the trainer answers the latest observation it has seen with a reset.
5. A restarted sim_node (killed, crashed, relaunched) starts its sim time again near zero:
   after ``answer_timeout_s`` without progress, observations whose stamps went back are
   taken as a new simulator. The episode in progress ends there (logged with the steps it
   had, neither success nor collision), the action sent to the old simulator is dropped
   (its transition never completed, so it was never stored), and the trainer resets the
   new one. Every stored transition is one simulator's (s, a, r, s'), and none is lost.
   An interrupted episode is not a complete one: ``episodes`` and the summary's
   successes, return and steps count complete episodes only, and with ``learn: false``
   the interrupted test episode is run again from its own start pose, so an evaluation
   over topics tests the same starts as the in-process one.
   A restarted agent_node needs nothing: sim_node resends the unanswered observation and
   the new agent answers it.

With ``learn: false`` the node only runs episodes (evaluation, the demo): it forwards
agent_node's commands unchanged, resets at episode ends, records the bag and
``episodes.csv``, sends no weights, and stops after ``episodes`` complete episodes (0:
after ``steps`` steps), writing ``summary.json`` with successes, mean return and steps. Its
episodes start where the in-process evaluation's do (:class:`StartPoses`): the maze start
plus a uniform offset of ``eval_start_noise_m`` / ``eval_start_noise_yaw_rad`` drawn from
``eval_seed``, so N deterministic episodes are N different trajectories, the same N as
``qrl-nav evaluate``'s. Training episodes start at the maze start, as in-process.

Checkpoints (``output_dir/checkpoint.pt``, written atomically at episode ends every
``checkpoint_every`` steps) hold the learner, buffer, RNG states and counters; a trainer
started on a directory with a checkpoint resumes from it with a fresh episode. Every
message received or sent is recorded to a rosbag2 MCAP bag ``output_dir/bag_<n>``.
Transitions match the in-process environment for the same actions; the action sequence
itself after ``learning_starts`` depends on when agent_node receives new weights.

:class:`TopicTrainer` is the protocol and the learning, free of any middleware; the node
shell around it is :mod:`qrl_nav.nodes.trainer_node`.
"""

import array
import math
from pathlib import Path
import time

import numpy as np

from qrl_nav import transport
from qrl_nav.errors import CheckpointError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import flat_parameters
from qrl_nav.learner.run import (
    RESUME_KEYS,
    Learning,
    check_resumable,
    load_run_config,
    policy_metadata,
)
from qrl_nav.mdp.episode import EpisodeTracker, Observation
from qrl_nav.mdp.features import FeatureConfig, observation_from_messages, odom_pose
from qrl_nav.mdp.kinematics import DiffDrive, twist_command, wheels_to_twist
from qrl_nav.mdp.reward import RewardConfig
from qrl_nav.nodes.common import Throttle
from qrl_nav.transport import msgs
from sim_node.mazes import load_maze

START_SETTLE_S = 0.3
_KEEP_STAMPS = 8


class StartPoses:
    """
    Start poses of test episodes, drawn as ``MazeEnv.reset`` draws them for an evaluation.

    The maze start plus a uniform offset in ``[-noise_m, noise_m]`` per axis, then in
    ``[-noise_yaw_rad, noise_yaw_rad]`` for the yaw, from a generator seeded once with
    ``seed`` (Gymnasium's ``np_random``: PCG64 of a SeedSequence), one pose per episode.
    """

    def __init__(self, maze, noise_m: float = 0.0, noise_yaw_rad: float = 0.0,
                 seed: int | None = None) -> None:
        self.maze = load_maze(maze)
        self.noise_m, self.noise_yaw_rad = float(noise_m), float(noise_yaw_rad)
        self.rng = np.random.default_rng(seed)

    def next(self) -> tuple[float, float, float]:
        """Return the next episode's (x m, y m, yaw rad)."""
        x, y = (float(value) for value in self.maze.start_xy)
        yaw = float(self.maze.start_yaw)
        if self.noise_m > 0.0:
            dx, dy = self.rng.uniform(-self.noise_m, self.noise_m, 2)
            x, y = x + float(dx), y + float(dy)
        if self.noise_yaw_rad > 0.0:
            yaw += float(self.rng.uniform(-self.noise_yaw_rad, self.noise_yaw_rad))
        return x, y, yaw


class TopicTrainer(Learning):
    """The trainer's learning and lockstep protocol, free of any middleware."""

    def __init__(self, config: TrainConfig, out_dir: str | Path, features: FeatureConfig,
                 publish_weights_every: int = 10, answer_timeout_s: float = 3.0,
                 log=None, learn: bool = True, max_episodes: int = 0,
                 start_poses: StartPoses | None = None) -> None:
        super().__init__(config, out_dir)
        # None: every episode starts at the maze start (training).
        self.start_poses = start_poses
        self.next_pose: tuple[float, float, float] | None = None
        self.episode_pose: tuple[float, float, float] | None = None  # the running episode's
        self.learn = learn
        self.max_episodes = int(max_episodes)
        self.results: list[dict] = []
        self.features = features
        self.drive: DiffDrive = features.drive
        self.publish_weights_every = max(1, int(publish_weights_every))
        self.answer_timeout_s = answer_timeout_s
        self.log = log or (lambda message: None)
        self.maze = load_maze(config.maze)
        self.tracker = EpisodeTracker(self.maze.goal_xy, self.maze.goal_radius_m,
                                      config.max_episode_steps,
                                      RewardConfig(variant=config.reward_variant))
        self.episode_return = 0.0
        # Protocol state.
        self.state = 'start'  # 'start' | 'reset' | 'act' | 'step' | 'done'
        self.scans: dict[int, object] = {}
        self.odoms: dict[int, object] = {}
        self.proposals: dict[int, object] = {}
        self.collision: bool | None = None  # first /collision after our last answer
        self.latest_stamp_ns: int | None = None
        self.last_seen_stamp_ns: int | None = None  # of the scan that arrived last
        self.restarts = 0  # simulators seen to restart
        self.completed_stamp_ns = -1
        self.answer: dict = {}
        self.answered_stamp_ns: int | None = None
        self.pending_action: np.ndarray | None = None
        self.first_scan_s: float | None = None
        self.progress_s = time.monotonic()
        self.started_s = time.monotonic()
        self.warn_throttle = Throttle(10.0)
        if learn and self.run_dir.checkpoint_path.exists():
            self.load_checkpoint()
        self.begin()

    # -- inputs -------------------------------------------------------------------------

    def on_scan(self, msg, now_s: float) -> dict:
        stamp = transport.time_to_ns(msg.header.stamp)
        self.last_seen_stamp_ns = stamp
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
            return {}
        if self.state == 'done' or now_s - self.progress_s <= self.answer_timeout_s:
            return {}
        seen = self.last_seen_stamp_ns
        if seen is not None and seen < max(self.completed_stamp_ns, self.answered_stamp_ns or -1):
            return self._restarted(seen, now_s)
        if self.state == 'act' and self.warn_throttle('agent'):
            self.log(f'no command from agent_node for the observation at '
                     f'{self.completed_stamp_ns / 1e9:.3f} s; is it running with lockstep:=true '
                     f'cmd_type:=twist_stamped?')
        elif self.state == 'reset' and seen is not None and seen != self.answered_stamp_ns:
            self.log(f'no observation after the reset; resetting again at {seen / 1e9:.3f} s')
            return self._send_reset(seen, now_s)
        return {}

    def _restarted(self, stamp: int, now_s: float) -> dict:
        """Observations went back in time: a new sim_node. End the episode, reset the new one."""
        self.restarts += 1
        steps = self.tracker.steps if self.state in ('act', 'step') else 0
        self.log(f'observations went back to {stamp / 1e9:.3f} s from '
                 f'{max(self.completed_stamp_ns, self.answered_stamp_ns or -1) / 1e9:.3f} s: '
                 f'sim_node restarted (restart {self.restarts}); '
                 + (f'episode {self.episode + 1} ends after {steps} steps; ' if steps else '')
                 + 'resetting')
        if steps:
            self._end_episode(None)
            if not self.learn:  # a test episode cut short is run again from its start
                self.next_pose = self.episode_pose
        # Forget the old simulator's stamps: the new one counts from zero again.
        self.completed_stamp_ns, self.latest_stamp_ns = -1, stamp
        for by_stamp in (self.scans, self.odoms, self.proposals):
            for old in [key for key in by_stamp if key != stamp]:
                del by_stamp[old]
        return self._send_reset(stamp, now_s)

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
            # this episode has its start; the next draws anew
            self.episode_pose, self.next_pose = self.next_pose, None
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
        if self.learn and self.exploring_randomly():
            drive = self.drive
            left, right = self.random_action(np.full(2, drive.wheel_speed_min_radps),
                                             np.full(2, drive.wheel_speed_max_radps))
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
        if self.next_pose is None:  # a reset resent for the same episode keeps its pose
            self.next_pose = (self.start_poses.next() if self.start_poses is not None else
                              (*map(float, self.maze.start_xy), float(self.maze.start_yaw)))
        x, y, yaw = self.next_pose
        pose = msgs.PoseWithCovarianceStamped()
        pose.header.stamp, pose.header.frame_id = transport.ns_to_time(stamp), 'odom'
        pose.pose.pose.position.x, pose.pose.pose.position.y = x, y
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
        self.store(transition.obs, transition.next_obs, transition.action,
                   transition.reward, transition.terminated)
        self.episode_return += transition.reward
        out = {}
        if self.learn and self.learning():
            self.update()
            if self.learner.updates % self.publish_weights_every == 0:
                out = self._weights_message()
        self.step_done()
        done = self.global_step >= self.config.steps
        if transition.terminated or transition.truncated:
            self._end_episode(transition)
            self.state = 'reset'
            done = done or 0 < self.max_episodes <= self.complete_episodes()
        if done:
            self.finish()
        return out

    def _end_episode(self, transition) -> None:
        """Log an episode that ended (``transition`` None: cut short by a restarted sim)."""
        success = bool(transition and transition.success)
        collision = bool(transition and transition.collision)
        row = self.end_episode(self.episode_return, self.tracker.steps, success, collision)
        self.results.append({'return': row['return'], 'steps': row['steps'],
                             'success': success, 'collision': collision,
                             'interrupted': transition is None})
        self.log(f'episode {self.episode}: return {self.episode_return:.2f}, '
                 f'{self.tracker.steps} steps, success {success}, '
                 f'step {self.global_step}/{self.config.steps}'
                 + ('' if transition else ', interrupted'))
        if self.learn and self.checkpoint_due():
            self.save_checkpoint()

    def policy_metadata(self) -> dict:
        """Return the run's policy metadata, with the LiDAR range of this trainer's features."""
        return policy_metadata(self.config, self.global_step, self.learner.actor,
                               self.features.max_range_m)

    def complete_episodes(self) -> int:
        """Episodes that ended by the episode rule (success, collision or time limit)."""
        return self.episode - sum(result['interrupted'] for result in self.results)

    def finish(self) -> None:
        """Write the checkpoint, policy (learning) and summary; stop answering."""
        self.state = 'done'
        self._update_clocks()
        self.close()
        if self.learn:
            self.save_checkpoint()
        complete = [r for r in self.results if not r['interrupted']]
        successes = [r for r in complete if r['success']]
        returns = [r['return'] for r in complete]
        self.write_results({
            'model': self.config.model if self.learn else None,
            'episodes': self.complete_episodes(),
            'interrupted_episodes': len(self.results) - len(complete),
            'successes': len(successes),
            'reward_mean': round(float(np.mean(returns)), 4) if returns else None,
            'steps_mean': (round(float(np.mean([r['steps'] for r in successes])), 2)
                           if successes else None),
            'mode': 'topics (trainer_node, ' + ('learning' if self.learn
                                               else 'episodes only') + ')',
            'episodes_detail': self.results}, policy=self.learn)

    # -- checkpoints --------------------------------------------------------------------

    def save_checkpoint(self) -> None:
        """Everything to resume: learner, buffer, RNGs, counters (at an episode end)."""
        super().save_checkpoint({'source': 'trainer_node', 'results': self.results})

    def load_checkpoint(self) -> None:
        state = self.run_dir.load_checkpoint()
        path = str(self.run_dir.checkpoint_path)
        wanted = {key: (getattr(self.config.ddpg, key[5:]) if key.startswith('ddpg.')
                        else getattr(self.config, key)) for key in RESUME_KEYS}
        check_resumable(load_run_config(state), wanted, path)
        if state['global_step'] >= self.config.steps:
            raise CheckpointError(f'{path}: run is finished ({state["global_step"]} of '
                                  f'{self.config.steps} steps); raise the steps parameter')
        self.restore(state)
        self.results = list(state.get('results', []))  # absent in checkpoints before 2026-12-15
        self.log(f'resuming {self.out_dir} at step {self.global_step}, episode {self.episode}')


def _trim(by_stamp: dict) -> None:
    """
    Keep only the last few entries received (old, unused ones are dropped).

    By arrival, not by stamp: agent_node's watchdog stamps its zero commands with its own
    clock, far ahead of sim time, and must not crowd out the commands that count.
    """
    while len(by_stamp) > _KEEP_STAMPS:
        del by_stamp[next(iter(by_stamp))]

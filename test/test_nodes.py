# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Node logic without a middleware, checked against the in-process MazeEnv.

sim_node's Simulator, agent_node's Agent and trainer_node's TopicTrainer are wired by an
in-memory bus that delivers in a random order, with repeats and resends. No DDS
participant is created here: only message classes are used.
"""

import csv
import json
import math
import random

from env_replay import replay_in_env
import numpy as np
import pytest
import torch

from qrl_nav import transport
from qrl_nav.errors import CheckpointError, ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import DDPGConfig, flat_parameters
from qrl_nav.mdp.episode import EpisodeTracker, Observation
from qrl_nav.mdp.features import FeatureConfig, observation_from_messages, yaw_from_quaternion
from qrl_nav.mdp.kinematics import DiffDrive, clip_wheels, twist_command, wheels_to_twist
from qrl_nav.nodes.agent_node import Agent, load_actor
from qrl_nav.nodes.topic_trainer import TopicTrainer
from qrl_nav.transport import msgs

torch.set_num_threads(1)
DRIVE = DiffDrive()
FEATURES = FeatureConfig()


def stamp_of(msg) -> int:
    """Return a stamped message's header stamp in nanoseconds."""
    return transport.time_to_ns(msg.header.stamp)


def scan_msg(ranges, angle_min=-math.pi, stamp=1_000, increment=None):
    n = len(ranges)
    increment = increment or 2 * math.pi / n
    msg = msgs.LaserScan(angle_min=angle_min, angle_increment=increment,
                         angle_max=angle_min + (n - 1) * increment, range_max=5.0,
                         ranges=list(ranges))
    msg.header.stamp = transport.ns_to_time(stamp)
    return msg


def odom_msg(x=0.5, y=0.5, yaw=0.0, linear=0.0, angular=0.0, stamp=1_000):
    msg = msgs.Odometry()
    msg.header.stamp = transport.ns_to_time(stamp)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = linear, angular
    return msg


def make_agent(**kwargs) -> Agent:
    actor, _, _ = load_actor('c_7_7', seed=3)
    return Agent(actor, FEATURES, **kwargs)


def twist_of(command):
    return command.twist if hasattr(command, 'twist') else command


# -- pure helpers -----------------------------------------------------------------------

def test_commands_are_clipped_float32_and_nan_is_refused():
    assert clip_wheels(12.0, -3.0) == (10.0, 0.0)
    left, right = clip_wheels(1.1, 2.2)
    assert (left, right) == (float(np.float32(1.1)), float(np.float32(2.2)))
    assert clip_wheels(math.nan, 1.0) is None
    # A twist made from float32 wheel speeds gives exactly those speeds back.
    wheels = np.float32([3.3, 7.7])
    twist = wheels_to_twist(float(wheels[0]), float(wheels[1]), DRIVE.wheel_radius_m,
                            DRIVE.wheel_separation_m)
    assert twist_command(*twist) == (float(wheels[0]), float(wheels[1]))


def test_observation_from_any_scan_layout():
    ranges = np.linspace(0.5, 4.5, 360)
    odom = odom_msg(yaw=0.3, linear=0.2, angular=0.1)
    reference = observation_from_messages(scan_msg(ranges), odom, FEATURES)
    # The same rays in a 0..2pi layout: ray j of the new scan is ray (j + 180) % 360.
    rolled = np.roll(ranges, -180)
    shifted = observation_from_messages(scan_msg(rolled, angle_min=0.0), odom, FEATURES)
    np.testing.assert_array_equal(reference, shifted)
    assert reference[3] == pytest.approx(0.3)


def test_episode_tracker_follows_the_env_rules():
    tracker = EpisodeTracker((2.5, 2.5), 0.4, max_steps=2)
    features = np.zeros(6, np.float32)
    tracker.start(Observation(0, features, (0.5, 0.5, 0.0), False))
    step = tracker.step(np.float32([1, 1]), Observation(1, features, (0.6, 0.5, 0.0), False))
    assert step.reward == pytest.approx(math.hypot(2, 2) - math.hypot(1.9, 2))
    assert not step.terminated and not step.truncated
    step = tracker.step(np.float32([1, 1]), Observation(2, features, (0.6, 0.5, 0.0), False))
    assert step.reward == -0.2 and step.truncated and not step.terminated
    tracker.start(Observation(3, features, (2.3, 2.3, 0.0), False))
    step = tracker.step(np.float32([0, 0]), Observation(4, features, (2.3, 2.3, 0.0), True))
    assert step.terminated and step.success and not step.collision and step.reward == 10.0


# -- agent ------------------------------------------------------------------------------

def test_agent_lockstep_answers_each_observation_once_with_its_stamp():
    agent = make_agent(cmd_type='twist_stamped', lockstep=True)
    ranges = np.full(360, 2.0)
    assert agent.on_scan(scan_msg(ranges, stamp=5), 0.0, 0) is None
    command = agent.on_odom(odom_msg(stamp=5), 0.0, 0)
    assert stamp_of(command) == 5
    # the twist of the actor's wheel speeds for this scan and odom, clipped to [0, 10] rad/s
    obs = observation_from_messages(scan_msg(ranges, stamp=5), odom_msg(stamp=5), FEATURES)
    actor, _, _ = load_actor('c_7_7', seed=3)
    with torch.no_grad():
        wheels = actor(torch.as_tensor(obs)[None])[0].clamp(0.0, 10.0).tolist()
    assert twist_command(command.twist.linear.x, command.twist.angular.z) == pytest.approx(
        wheels, abs=1e-5)
    assert len(set(wheels)) == 2  # turning: both twist components carry the action
    # A resent observation gets the same command, the odom of it nothing.
    assert agent.on_scan(scan_msg(ranges, stamp=5), 0.1, 0) is command
    assert agent.on_odom(odom_msg(stamp=5), 0.1, 0) is None
    # Mismatched stamps wait for the pair.
    assert agent.on_odom(odom_msg(stamp=6), 0.2, 0) is None
    assert stamp_of(agent.on_scan(scan_msg(ranges, stamp=6), 0.2, 0)) == 6


@pytest.mark.parametrize('ranges', [
    np.full(360, math.nan),  # NaN everywhere
    np.full(100, 1.0),  # a short scan: 100 one-degree rays from -pi miss -pi/4, 0, pi/4
    np.zeros(0),  # empty
])
def test_agent_publishes_zero_for_unusable_scans(ranges):
    warnings = []
    agent = make_agent(warn=warnings.append)
    scan = scan_msg(ranges, increment=math.radians(1.0)) if len(ranges) else msgs.LaserScan()
    agent.on_scan(scan, 0.0, 0)
    agent.on_odom(odom_msg(), 0.0, 0)
    command = agent.tick(0.1, 0)
    assert (command.linear.x, command.angular.z) == (0.0, 0.0)
    assert warnings and 'zero command' in warnings[0]
    agent.tick(0.2, 0)
    assert len(warnings) == 1  # throttled


def test_agent_drives_on_a_clockwise_scan_as_on_the_same_scan_counter_clockwise():
    """A LiDAR whose driver lists rays clockwise (a negative increment) gives the same command."""
    ranges = np.random.default_rng(5).uniform(0.3, 4.0, 360)
    increment = 2 * math.pi / 360
    clockwise = scan_msg(ranges[::-1], math.pi - increment, increment=-increment)
    commands = []
    for scan in (scan_msg(ranges), clockwise):
        agent = make_agent()
        agent.on_scan(scan, 0.0, 0)
        agent.on_odom(odom_msg(linear=0.1), 0.0, 0)
        command = agent.tick(0.1, 0)
        commands.append((command.linear.x, command.angular.z))
    assert commands[0] == commands[1] and commands[0] != (0.0, 0.0)


def test_agent_watchdog_zeroes_stale_sensors():
    agent = make_agent(watchdog_timeout_s=0.5)
    agent.on_scan(scan_msg(np.full(360, 2.0)), 10.0, 0)
    agent.on_odom(odom_msg(linear=0.1), 10.0, 0)
    moving = agent.tick(10.1, 0)
    assert moving.linear.x != 0.0
    assert agent.watchdog(10.4, 0) is None
    zero = agent.watchdog(10.51, 0)
    assert (zero.linear.x, zero.angular.z) == (0.0, 0.0)
    assert agent.watchdog(10.6, 0) is None  # once
    assert agent.tick(10.7, 0).linear.x == 0.0
    # Fresh data brings the policy back.
    agent.on_scan(scan_msg(np.full(360, 2.0)), 11.0, 0)
    agent.on_odom(odom_msg(linear=0.1), 11.0, 0)
    assert agent.tick(11.1, 0).linear.x != 0.0


def test_agent_takes_weights_of_the_right_length_only():
    warnings = []
    agent = make_agent(warn=warnings.append, accept_weights=True)
    other, _, _ = load_actor('c_7_7', seed=9)
    flat = flat_parameters(other)
    assert not agent.on_weights(msgs.Float32MultiArray(data=flat[:-1].tolist()),
                                lambda: 'writer 42')
    assert 'refused policy_weights from writer 42' in warnings[-1]
    assert '120 values, the actor c_7_7 has 121' in warnings[-1]
    bad = flat.clone()
    bad[0] = math.nan
    assert not agent.on_weights(msgs.Float32MultiArray(data=bad.tolist()))
    assert len(warnings) == 1 and agent.weights_refused == 2  # counted, logged once
    agent.weights_throttle.last.clear()  # as if WEIGHTS_WARN_PERIOD_S had passed
    bad[0] = math.inf
    assert not agent.on_weights(msgs.Float32MultiArray(data=bad.tolist()))
    assert 'NaN or inf' in warnings[-1] and '(3 refused so far)' in warnings[-1]
    assert agent.on_weights(msgs.Float32MultiArray(data=flat.tolist()))
    assert torch.equal(flat_parameters(agent.actor), flat) and agent.weights_taken == 1


def test_agent_refuses_weights_unless_enabled():
    warnings = []
    agent = make_agent(warn=warnings.append)  # the default, as ros2 run and deploy
    before = flat_parameters(agent.actor).clone()
    other, _, _ = load_actor('c_7_7', seed=9)
    for _ in range(3):
        assert not agent.on_weights(msgs.Float32MultiArray(data=flat_parameters(other).tolist()))
    assert torch.equal(flat_parameters(agent.actor), before)
    assert agent.weights_refused == 3 and agent.weights_taken == 0
    assert len(warnings) == 1 and 'accept_policy_weights is false' in warnings[0]


def test_load_actor_errors_name_the_choices():
    with pytest.raises(CheckpointError, match='neither'):
        load_actor('no_such_policy')
    with pytest.raises(CheckpointError, match='empty'):
        load_actor('')
    with pytest.raises(ConfigError, match=r'allow_untrained:=true.*') as refused:
        load_actor('c_256_256', allow_untrained=False)
    assert 'c_256_256_3x3' in str(refused.value)  # the trained policies of that model
    with pytest.raises(ConfigError, match='q_8_5_3x3, q_8_5_4x4, q_8_5_5x5'):
        load_actor('q_8_5', allow_untrained=False)


def test_commands_beyond_the_robots_limits_are_scaled_down_once_warned():
    warnings = []
    actor, _, _ = load_actor('c_7_7', seed=3)
    agent = Agent(actor, FeatureConfig(), warn=warnings.append, max_linear_mps=0.22,
                  max_angular_radps=2.84)
    fast = agent.command(10.0, 10.0, 0)  # 0.35 m/s straight on: scaled to 0.22
    assert fast.linear.x == pytest.approx(0.22) and fast.angular.z == pytest.approx(0.0)
    turn = agent.command(0.0, 10.0, 0)  # 0.175 m/s and 1.52 rad/s: within both
    assert turn.linear.x == pytest.approx(0.175) and turn.angular.z == pytest.approx(0.35 / 0.23)
    spin = Agent(actor, FeatureConfig(), max_angular_radps=1.0).command(0.0, 10.0, 0)
    assert spin.angular.z == pytest.approx(1.0)  # the curvature is kept
    assert spin.linear.x == pytest.approx(0.175 / (0.35 / 0.23))
    assert len(warnings) == 1 and 'scaled down' in warnings[0]


def test_a_policy_file_carries_the_lidar_range_of_its_training(tmp_path):
    from qrl_nav.cli import main
    out = tmp_path / 'run'
    assert main(['train', '--model', 'c_7_7', '--maze', '3x3', '--steps', '120',
                 '--learning-starts', '60', '--quiet', '--no-eval', '--out', str(out)]) == 0
    _, _, metadata = load_actor(str(out))
    assert metadata['max_range_m'] == FeatureConfig.max_range_m == 5.0
    _, _, shipped = load_actor('q_8_5_3x3')  # from before the key: the training value
    assert shipped.get('max_range_m', FeatureConfig.max_range_m) == 5.0


def test_a_lidar_shorter_than_the_policys_range_is_warned_once():
    warnings = []
    actor, _, _ = load_actor('c_7_7', seed=3)
    agent = Agent(actor, FeatureConfig(max_range_m=5.0), warn=warnings.append)
    scan = msgs.LaserScan(range_max=3.5)
    agent.on_scan(scan, 0.0, 0)
    agent.on_scan(scan, 0.1, 1)
    assert len(warnings) == 1 and 'range_max 3.5 m' in warnings[0]
    Agent(actor, FeatureConfig(max_range_m=5.0), warn=warnings.append).on_scan(
        msgs.LaserScan(range_max=12.0), 0.0, 0)
    assert len(warnings) == 1


# -- sim --------------------------------------------------------------------------------

def test_map_to_odom_on_tf_static_can_be_left_to_a_localiser():
    from sim_node.node import Simulator
    sim = Simulator('3x3', 24, 5.0, 0.5, DiffDrive(), lockstep=True)
    frames = [t.child_frame_id for t in sim.static_messages()['tf_static'].transforms]
    assert frames == ['odom', 'base_scan']
    sim.map_to_odom = False  # publish_map_to_odom: false
    frames = [t.child_frame_id for t in sim.static_messages()['tf_static'].transforms]
    assert frames == ['base_scan']


def test_sim_lockstep_takes_one_answer_per_observation():
    from sim_node.node import Simulator

    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)
    try:
        first = sim.reset(0.5, 0.5, 0.0)
        stamp = stamp_of(first['scan'])
        assert stamp > 0 and set(first) == {'clock', 'collision', 'scan', 'odom', 'tf'}
        assert sim.command((5.0, 5.0), stamp + 1) == {}  # answers no observation
        after = sim.command((5.0, 5.0), stamp)
        assert stamp_of(after['odom']) == stamp + 500_000_000
        assert sim.command((5.0, 5.0), stamp) == {}  # late duplicate
        assert sim.reset(0.5, 0.5, 0.0, stamp) == {}  # a reset for an old observation
        assert 'collision' not in sim.resend()
        fresh = sim.reset(0.5, 0.5, 0.0, stamp_of(after['scan']))
        assert fresh['odom'].pose.pose.position.x == 0.5 and not fresh['collision'].data
        assert sim.reset(0.5, 0.5, 0.0, 0)  # stamp zero: unconditional
        with pytest.raises(ValueError, match='wall'):
            sim.reset(0.05, 0.05, 0.0)
    finally:
        sim.close()


def test_sim_steps_of_20_ms_keep_the_control_period_and_tick_resets_by_one():
    from sim_node.node import Simulator

    sim = Simulator('3x3', 24, 5.0, 0.5, DRIVE, lockstep=True, physics_dt_s=0.02)
    try:
        assert (sim.substeps, sim.world.physics_dt_s) == (25, 0.02)
        first = sim.reset(0.5, 0.5, 0.0)
        after = sim.command((5.0, 5.0), stamp_of(first['scan']))
        assert stamp_of(after['odom']) == stamp_of(first['scan']) + 500_000_000
        again = sim.reset(0.5, 0.5, 0.0, stamp_of(after['scan']))
        assert stamp_of(again['scan']) == stamp_of(after['scan']) + 20_000_000
    finally:
        sim.close()


# -- the three together, over a scrambling in-memory bus -----------------------------------

class Bus:
    """Deliver messages between the node logics in a random order, with repeats."""

    def __init__(self, sim, agent, trainer, seed: int) -> None:
        self.sim, self.agent, self.trainer = sim, agent, trainer
        self.rng = random.Random(seed)
        self.queue: list = []
        self.now_s = 0.0
        self.commands = []
        self.resets = []  # every initialpose the trainer sent (resends included)

    def post(self, source: str, messages: dict) -> None:
        if messages is None:
            return
        if not isinstance(messages, dict):
            messages = {'proposal': messages}
        for topic, msg in messages.items():
            self.queue.append((source, topic, msg))

    def deliver(self, source, topic, msg) -> None:
        now = self.now_s
        if source == 'sim':
            if topic == 'scan':
                self.post('agent', self.agent.on_scan(msg, now, 0))
                self.post('trainer', self.trainer.on_scan(msg, now))
            elif topic == 'odom':
                self.post('agent', self.agent.on_odom(msg, now, 0))
                self.post('trainer', self.trainer.on_odom(msg, now))
            elif topic == 'collision':
                self.post('trainer', self.trainer.on_collision(msg, now))
        elif source == 'agent':
            self.post('trainer', self.trainer.on_proposal(msg, now))
        elif topic == 'command':
            self.commands.append(msg)
            twist = msg.twist
            self.post('sim', self.sim.command(twist_command(twist.linear.x, twist.angular.z),
                                              stamp_of(msg)))
        elif topic == 'initialpose':
            self.resets.append(msg)
            pose = msg.pose.pose
            q = pose.orientation
            self.post('sim', self.sim.reset(pose.position.x, pose.position.y,
                                            yaw_from_quaternion(q.x, q.y, q.z, q.w),
                                            stamp_of(msg)))
        elif topic == 'policy_weights':
            self.agent.on_weights(msg)

    def run(self, max_rounds: int = 200_000, until=None) -> None:
        """Deliver until the trainer is done (or ``until()`` holds); fail if it stalls."""
        for _ in range(max_rounds):
            if self.trainer.state == 'done' or until is not None and until():
                return
            self.now_s += 0.001
            if not self.queue or self.rng.random() < 0.01:
                self.post('sim', self.sim.resend())  # resends, as the sim's timer does
                self.post('trainer', self.trainer.tick(self.now_s))
                continue
            # Any pending message may go first: cross-topic order is not guaranteed.
            source, topic, msg = self.queue.pop(self.rng.randrange(len(self.queue)))
            self.deliver(source, topic, msg)
            if topic != 'collision' and self.rng.random() < 0.02:
                # A repeat (a reliable topic never repeats, and collision is sent once).
                self.deliver(source, topic, msg)
        trainer = self.trainer
        raise AssertionError(
            f'the loop stalled in state {trainer.state}: answered {trainer.answered_stamp_ns}, '
            f'completed {trainer.completed_stamp_ns}, sim pending {self.sim.pending_stamp_ns} '
            f'answered {self.sim.answered}, scans {sorted(trainer.scans)}, odoms '
            f'{sorted(trainer.odoms)}, collision {trainer.collision}, queue {len(self.queue)}')


def test_lockstep_transitions_equal_the_env(tmp_path):
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', seed=4, steps=160, checkpoint_every=80,
                         max_episode_steps=30,
                         ddpg=DDPGConfig(learning_starts=60, batch_size=8, buffer_size=500))
    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)
    agent = make_agent(cmd_type='twist_stamped', lockstep=True, exploration_noise=1.0,
                       accept_weights=True)
    trainer = TopicTrainer(config, tmp_path / 'run', FEATURES, publish_weights_every=5)
    bus = Bus(sim, agent, trainer, seed=1)
    try:
        bus.post('sim', sim.reset(0.5, 0.5, 0.0))  # sim_node's start-up observation
        bus.run()
    finally:
        sim.close()
    buffer = trainer.buffer
    assert trainer.global_step == len(buffer) == 160 and trainer.episode >= 5
    assert agent.weights_taken > 0 and agent.weights_refused == 0
    assert (tmp_path / 'run' / 'checkpoint.pt').exists()
    assert (tmp_path / 'run' / 'policy.pt').exists()
    # Random actions before learning_starts come from the trainer's own seeded generator.
    expected = np.random.default_rng(config.seed + 1).uniform(0, 10, size=2).astype(np.float32)
    np.testing.assert_array_equal(buffer.actions[0], expected)
    errors = replay_in_env(buffer.obs[:160], buffer.actions[:160], buffer.rewards[:160],
                           buffer.next_obs[:160], buffer.dones[:160], '3x3', 30)
    assert errors['episodes'] == trainer.episode + (trainer.tracker.steps < 30
                                                    and not buffer.dones[159])
    assert errors['done_mismatches'] == 0
    assert errors['obs_error'] <= 1e-6 and errors['next_obs_error'] <= 1e-6
    assert errors['reward_error'] <= 1e-6


def test_trainer_resumes_from_its_checkpoint(tmp_path):
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', seed=2, steps=60, checkpoint_every=20,
                         max_episode_steps=15,
                         ddpg=DDPGConfig(learning_starts=10, batch_size=4, buffer_size=100))
    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)
    agent = make_agent(cmd_type='twist_stamped', lockstep=True)
    first = TopicTrainer(config, tmp_path, FEATURES)
    try:
        config.steps = 30
        bus = Bus(sim, agent, first, seed=2)
        bus.post('sim', sim.reset(0.5, 0.5, 0.0))
        bus.run()
        saved_step = first.global_step
        config.steps = 60
        second = TopicTrainer(config, tmp_path, FEATURES)
        assert second.global_step == saved_step and len(second.buffer) == saved_step
        bus = Bus(sim, agent, second, seed=3)
        bus.post('sim', sim.resend())  # the sim still waits on its last observation
        bus.run()
    finally:
        sim.close()
    assert second.global_step == 60
    with pytest.raises(CheckpointError, match='finished'):
        TopicTrainer(config, tmp_path, FEATURES)


def test_sim_free_running_holds_the_latest_command():
    from sim_node.node import Simulator

    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=False)
    try:
        start = sim.reset(0.5, 0.5, 0.0, stamp_ns=123)  # any stamp resets when free-running
        assert sim.command((4.0, 4.0), None) == {}  # taken, applied at the next tick
        assert sim.command((4.0, 4.0), 999) == {}  # stamps do not matter either
        moved = sim.step()
        assert moved['odom'].pose.pose.position.x > start['odom'].pose.pose.position.x
        assert stamp_of(moved['odom']) - stamp_of(start['odom']) == 500_000_000
        assert sim.resend() == {}
    finally:
        sim.close()


def test_sim_lockstep_unstamped_commands_answer_the_pending_observation():
    from sim_node.node import Simulator

    sim = Simulator('3x3', 24, 5.0, 0.5, DRIVE, lockstep=True)
    try:
        first = stamp_of(sim.reset(0.5, 0.5, 0.0)['scan'])
        second = sim.command((2.0, 2.0))
        assert stamp_of(second['scan']) == first + 500_000_000
        assert len(second['scan'].ranges) == 24
        assert sim.dropped == 0
    finally:
        sim.close()


def test_trainer_resets_again_when_the_reset_gets_no_observation(tmp_path):
    logs = []
    config = TrainConfig(model='c_7_7', steps=10, ddpg=DDPGConfig(buffer_size=10))
    trainer = TopicTrainer(config, tmp_path, FEATURES, answer_timeout_s=3.0, log=logs.append)
    ranges = np.full(360, 2.0)
    trainer.on_scan(scan_msg(ranges, stamp=10), 100.0)
    assert trainer.tick(100.1) == {}  # settling
    first = trainer.tick(100.5)
    assert stamp_of(first['initialpose']) == 10 and trainer.state == 'reset'
    # The sim moved on without seeing it (say another node answered): a stray observation
    # without its collision message never completes; after the timeout, reset that one.
    trainer.on_scan(scan_msg(ranges, stamp=20), 101.0)
    trainer.on_odom(odom_msg(stamp=20), 101.0)
    assert trainer.state == 'reset' and trainer.tick(102.0) == {}
    again = trainer.tick(104.0)
    assert stamp_of(again['initialpose']) == 20 and logs
    # The fresh observation (with its collision) starts the episode and sends the weights.
    out = trainer.on_collision(msgs.Bool(data=False), 104.1)
    assert out == {}
    trainer.on_scan(scan_msg(ranges, stamp=30), 104.2)
    out = trainer.on_odom(odom_msg(stamp=30), 104.2)
    assert trainer.state == 'act' and 'policy_weights' in out
    # A repeat of an answered observation gets the same answer; an older one nothing.
    assert trainer.on_scan(scan_msg(ranges, stamp=20), 104.3) is trainer.answer
    assert trainer.on_scan(scan_msg(ranges, stamp=10), 104.3) == {}


def test_episodes_only_mode_forwards_the_policy_and_sends_no_weights(tmp_path):
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', max_episode_steps=12)
    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)
    agent = make_agent(cmd_type='twist_stamped', lockstep=True)
    weights = flat_parameters(agent.actor).clone()
    trainer = TopicTrainer(config, tmp_path, FEATURES, learn=False, max_episodes=2)
    bus = Bus(sim, agent, trainer, seed=5)
    try:
        bus.post('sim', sim.reset(0.5, 0.5, 0.0))
        bus.run()
    finally:
        sim.close()
    assert trainer.episode == 2 and not (tmp_path / 'checkpoint.pt').exists()
    assert torch.equal(flat_parameters(agent.actor), weights)
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['episodes'] == 2 and len(summary['episodes_detail']) == 2
    # Every forwarded command is the agent's own (its deterministic policy).
    n = trainer.global_step
    with torch.no_grad():
        expected = agent.actor(torch.as_tensor(trainer.buffer.obs[:n])).numpy()
    applied = [twist_command(*wheels_to_twist(float(a), float(b), DRIVE.wheel_radius_m,
                                              DRIVE.wheel_separation_m)) for a, b in expected]
    np.testing.assert_allclose(trainer.buffer.actions[:n], np.float32(applied), atol=1e-6)


def test_trainer_resets_when_another_node_answers_the_sim(tmp_path):
    logs = []
    config = TrainConfig(model='c_7_7', steps=10, ddpg=DDPGConfig(buffer_size=10))
    trainer = TopicTrainer(config, tmp_path, FEATURES, log=logs.append)
    ranges = np.full(360, 2.0)
    trainer.on_scan(scan_msg(ranges, stamp=10), 0.0)
    trainer.tick(1.0)  # first reset, answering 10
    for stamp in (20, 30):  # 20: the reset's observation; 30: nobody asked the trainer
        trainer.on_collision(msgs.Bool(data=False), 1.0)
        trainer.on_scan(scan_msg(ranges, stamp=stamp), 1.0)
        out = trainer.on_odom(odom_msg(stamp=stamp), 1.0)
    assert stamp_of(out['initialpose']) == 30 and 'another node' in logs[-1]
    assert trainer.global_step == 0 and len(trainer.buffer) == 0


def test_trainer_is_not_blocked_by_watchdog_commands(tmp_path):
    config = TrainConfig(model='c_7_7', steps=10, ddpg=DDPGConfig(buffer_size=10))
    trainer = TopicTrainer(config, tmp_path, FEATURES)
    ranges = np.full(360, 2.0)
    trainer.on_scan(scan_msg(ranges, stamp=10), 0.0)
    trainer.tick(1.0)
    trainer.on_collision(msgs.Bool(data=False), 1.0)
    trainer.on_scan(scan_msg(ranges, stamp=20), 1.0)
    trainer.on_odom(odom_msg(stamp=20), 1.0)
    agent = make_agent(cmd_type='twist_stamped', lockstep=True)
    for second in range(20):  # zero commands stamped with a wall clock
        trainer.on_proposal(agent.command(0.0, 0.0, (1_700_000_000 + second) * 10**9), 1.0)
    out = trainer.on_proposal(agent.command(1.0, 1.0, 20), 1.0)
    assert stamp_of(out['command']) == 20 and trainer.state == 'step'


def test_test_episodes_start_where_the_in_process_evaluation_starts(tmp_path):
    """learn: false resets to MazeEnv's seeded perturbed starts, one per episode."""
    from qrl_nav.learner.config import make_env
    from qrl_nav.nodes.topic_trainer import StartPoses
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', max_episode_steps=6)
    env = make_env(config, evaluation=True)
    env.reset(seed=config.eval_seed)
    expected = [env.unwrapped.world.pose()]
    for _ in range(2):
        env.reset()
        expected.append(env.unwrapped.world.pose())
    env.close()
    draws = StartPoses('3x3', config.eval_start_noise_m, config.eval_start_noise_yaw_rad,
                       config.eval_seed)
    np.testing.assert_allclose([draws.next() for _ in range(3)], expected, atol=1e-6)

    sim = Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)
    agent = make_agent(cmd_type='twist_stamped', lockstep=True)
    poses = StartPoses('3x3', config.eval_start_noise_m, config.eval_start_noise_yaw_rad,
                       config.eval_seed)
    trainer = TopicTrainer(config, tmp_path, FEATURES, learn=False, max_episodes=3,
                           start_poses=poses)
    starts = []
    reset = sim.reset

    def recording_reset(x, y, yaw, stamp_ns=None):
        out = reset(x, y, yaw, stamp_ns)
        if out and stamp_ns:
            starts.append(sim.world.pose())
        return out

    sim.reset = recording_reset
    bus = Bus(sim, agent, trainer, seed=2)
    try:
        bus.post('sim', reset(0.5, 0.5, 0.0))
        bus.run()
    finally:
        sim.close()
    assert trainer.episode == 3 and len(starts) == 3
    np.testing.assert_allclose(starts, expected, atol=1e-6)
    assert len({round(x, 9) for x, _, _ in starts}) == 3  # three distinct episodes


def test_a_resent_reset_keeps_the_episode_start(tmp_path):
    from qrl_nav.nodes.topic_trainer import StartPoses

    config = TrainConfig(model='c_7_7', steps=10, ddpg=DDPGConfig(buffer_size=10))
    trainer = TopicTrainer(config, tmp_path, FEATURES, learn=False,
                           start_poses=StartPoses('3x3', 0.05, 0.05, 7))
    ranges = np.full(360, 2.0)
    trainer.on_scan(scan_msg(ranges, stamp=10), 100.0)
    first = trainer.tick(100.5)['initialpose'].pose.pose
    trainer.on_scan(scan_msg(ranges, stamp=20), 101.0)
    again = trainer.tick(104.0)['initialpose'].pose.pose
    assert (again.position.x, again.position.y, again.orientation.z) == (
        first.position.x, first.position.y, first.orientation.z)
    assert abs(first.position.x - 0.5) > 0 and abs(first.position.x - 0.5) <= 0.05


def test_trainer_survives_a_restarted_sim_and_stores_only_whole_transitions(tmp_path):
    """A new Simulator mid-run (stamps start again near 0): the episode ends, none is lost."""
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', seed=6, steps=120, checkpoint_every=1000,
                         max_episode_steps=40,
                         ddpg=DDPGConfig(learning_starts=30, batch_size=8, buffer_size=500))
    logs = []
    sims = [Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)]
    agent = make_agent(cmd_type='twist_stamped', lockstep=True, exploration_noise=1.0,
                       accept_weights=True)
    trainer = TopicTrainer(config, tmp_path, FEATURES, answer_timeout_s=0.05, log=logs.append)
    bus = Bus(sims[0], agent, trainer, seed=4)
    try:
        bus.post('sim', sims[0].reset(0.5, 0.5, 0.0))
        for restart_at in (25, 70):  # mid-episode steps, before and after learning starts
            bus.run(until=lambda step=restart_at: trainer.global_step >= step)
            sims.append(Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True))
            bus.sim = sims[-1]  # the old one is gone; its messages in flight still arrive
            bus.post('sim', sims[-1].reset(0.5, 0.5, 0.0))  # sim_node's start-up observation
        bus.run()
    finally:
        for sim in sims:
            sim.close()
    assert trainer.global_step == len(trainer.buffer) == 120 and trainer.restarts == 2
    assert sum('sim_node restarted' in line for line in logs) == 2
    rows = list(csv.DictReader((tmp_path / 'episodes.csv').open()))
    lengths = [int(row['steps']) for row in rows]
    assert [int(row['global_step']) for row in rows] == np.cumsum(lengths).tolist()
    assert 0 <= 120 - sum(lengths) < 40  # the episode still running at the end
    assert sum(line.endswith('interrupted') for line in logs) == 2
    buffer = trainer.buffer
    errors = replay_in_env(buffer.obs[:120], buffer.actions[:120], buffer.rewards[:120],
                           buffer.next_obs[:120], buffer.dones[:120], '3x3', 40,
                           episode_lengths=lengths)
    assert errors['done_mismatches'] == 0, errors
    assert max(errors['obs_error'], errors['next_obs_error'], errors['reward_error']) <= 1e-6


def test_a_test_episode_cut_short_by_a_restarted_sim_is_run_again_from_its_start(tmp_path):
    """learn: false counts complete episodes only, and repeats the interrupted start pose."""
    from qrl_nav.nodes.topic_trainer import StartPoses
    from sim_node.node import Simulator

    config = TrainConfig(model='c_7_7', maze='3x3', seed=6, steps=10_000, max_episode_steps=30,
                         ddpg=DDPGConfig(buffer_size=500))
    logs = []
    sims = [Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True)]
    agent = make_agent(cmd_type='twist_stamped', lockstep=True, exploration_noise=0.0)
    trainer = TopicTrainer(config, tmp_path, FEATURES, answer_timeout_s=0.05, log=logs.append,
                           learn=False, max_episodes=3,
                           start_poses=StartPoses('3x3', 0.05, 0.05, 1000))
    bus = Bus(sims[0], agent, trainer, seed=5)
    try:
        bus.post('sim', sims[0].reset(0.5, 0.5, 0.0))
        bus.run(until=lambda: trainer.episode == 1 and trainer.state in ('act', 'step')
                and trainer.tracker.steps >= 4)
        sims.append(Simulator('3x3', 360, 5.0, 0.5, DRIVE, lockstep=True))
        bus.sim = sims[-1]
        bus.post('sim', sims[-1].reset(0.5, 0.5, 0.0))
        bus.run()
    finally:
        for sim in sims:
            sim.close()
    expected = StartPoses('3x3', 0.05, 0.05, 1000)
    starts = [expected.next() for _ in range(3)]
    rows = list(csv.DictReader((tmp_path / 'episodes.csv').open()))
    assert len(rows) == 4 and trainer.restarts == 1  # three complete, one cut short
    assert [result['interrupted'] for result in trainer.results] == [False, True, False, False]
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['episodes'] == 3 and summary['interrupted_episodes'] == 1
    complete = [r for r in trainer.results if not r['interrupted']]
    assert summary['successes'] == sum(r['success'] for r in complete)
    assert summary['reward_mean'] == pytest.approx(np.mean([r['return'] for r in complete]),
                                                   abs=1e-4)
    # The episode after the cut starts where the cut one did: the second start drawn.
    xs = [round(msg.pose.pose.position.x, 9) for msg in bus.resets]
    assert list(dict.fromkeys(xs)) == [round(x, 9) for x, _, _ in starts]

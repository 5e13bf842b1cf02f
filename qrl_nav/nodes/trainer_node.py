# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
trainer_node: DDPG over topics, with sim_node and agent_node in lockstep.

Data flow (``launch/train.launch.py``)::

    sim_node --scan, odom, collision, /clock--> agent_node, trainer_node
    agent_node --cmd_vel (TwistStamped: policy + exploration noise)--> trainer_node
    trainer_node --trainer/cmd_vel (TwistStamped) or initialpose--> sim_node
    trainer_node --policy_weights--> agent_node

This module is the ROS shell: parameters (``PARAMETERS``: TrainConfig's fields and
``ddpg.*`` with their defaults; ``publish_weights_every`` and ``answer_timeout_s`` can
change while it runs), topics and the bag. The protocol, the learning and the checkpoints are
:class:`~qrl_nav.nodes.topic_trainer.TopicTrainer`'s (see its module for the lockstep
protocol). Every message received or sent is recorded to a rosbag2 MCAP bag
``output_dir/bag_<n>``.
"""

from pathlib import Path
import time

from qrl_nav import transport
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import ACTOR_LOSS_CLIPS, NOISE_UNITS, DDPGConfig
from qrl_nav.mdp.features import FeatureConfig
from qrl_nav.mdp.reward import REWARD_VARIANTS
from qrl_nav.nodes.common import (
    MAX_RANGE,
    WHEEL_PARAMETERS,
    Param,
    declare_parameters,
    drive_from,
    on_live_change,
    run_node,
)
from qrl_nav.nodes.model_params import MODEL_OPTION_PARAMETERS
from qrl_nav.nodes.topic_trainer import StartPoses, TopicTrainer
from qrl_nav.transport import msgs

COMMAND_TOPIC = 'trainer/cmd_vel'
_TRAIN, _DDPG = TrainConfig(), DDPGConfig()
# TrainConfig's fields that are parameters (the others do not apply over topics).
TRAIN_PARAMETERS = {
    'model': Param(_TRAIN.model, 'zoo model: q_<qubits>_<layers>, h_<q>_<l>, c_<h1>_<h2>'),
    'maze': Param(_TRAIN.maze, "maze name or YAML path; must be sim_node's"),
    'seed': Param(_TRAIN.seed, 'seed of the learner, its replay sampling and random actions',
                  0, 2**31 - 1),
    'steps': Param(_TRAIN.steps, 'environment steps to train (learn) or to run at most',
                   1, 10**9),
    'checkpoint_every': Param(_TRAIN.checkpoint_every,
                              'steps between checkpoints (taken at episode ends)', 1, 10**9),
    **MODEL_OPTION_PARAMETERS,
    'reward_variant': Param(_TRAIN.reward_variant, "reading of the paper's reward (eq. 1)",
                            choices=REWARD_VARIANTS),
    'max_episode_steps': Param(_TRAIN.max_episode_steps, 'steps before an episode is cut off',
                               1, 10**6),
    'threads': Param(_TRAIN.threads, 'torch threads', 1, 256),
    'eval_seed': Param(_TRAIN.eval_seed,
                       "learn: false: seed of the episodes' start offsets (as qrl-nav evaluate)",
                       0, 2**31 - 1),
    'eval_start_noise_m': Param(_TRAIN.eval_start_noise_m,
                                'learn: false: uniform start offset per axis, +- (m)', 0.0, 0.5),
    'eval_start_noise_yaw_rad': Param(_TRAIN.eval_start_noise_yaw_rad,
                                      'learn: false: uniform start yaw offset, +- (rad)',
                                      0.0, 3.1416),
}
DDPG_PARAMETERS = {
    'ddpg.gamma': Param(_DDPG.gamma, 'discount factor', 0.0, 1.0),
    'ddpg.tau': Param(_DDPG.tau, 'target smoothing coefficient of the soft updates', 0.0, 1.0),
    'ddpg.batch_size': Param(_DDPG.batch_size, 'transitions per gradient step', 1, 10**6),
    'ddpg.buffer_size': Param(_DDPG.buffer_size, 'replay buffer capacity (transitions)',
                              1, 10**8),
    'ddpg.learning_starts': Param(_DDPG.learning_starts,
                                  'uniform random actions and no updates before this step',
                                  0, 10**9),
    'ddpg.learning_rate': Param(_DDPG.learning_rate, 'Adam step size of circuit and NN weights',
                                0.0, 1.0),
    'ddpg.output_learning_rate': Param(_DDPG.output_learning_rate,
                                       'Adam step size of circuit output weights', 0.0, 1.0),
    'ddpg.exploration_noise': Param(_DDPG.exploration_noise,
                                    "unused over topics: agent_node's exploration_noise adds "
                                    'the noise', 0.0, 10.0),
    'ddpg.noise_units': Param(_DDPG.noise_units, "exploration noise in 'wheel' rad/s or "
                                                 "'action_scale' units", choices=NOISE_UNITS),
    'ddpg.policy_frequency': Param(_DDPG.policy_frequency,
                                   'actor and target updates every n-th critic update',
                                   1, 1000),
    'ddpg.clip_actions': Param(_DDPG.clip_actions, "clip the actor's actions to the wheel "
                                                   'bounds in the TD target'),
    'ddpg.actor_loss_clip': Param(_DDPG.actor_loss_clip, "the actor loss's treatment of an "
                                  'action outside the bounds (docs/results/clip_study)',
                                  choices=ACTOR_LOSS_CLIPS),
}
PARAMETERS = {
    **TRAIN_PARAMETERS, **DDPG_PARAMETERS,
    'output_dir': Param('runs/trainer_node', 'run directory: checkpoint, policy, episodes.csv, '
                                             'summary, bag_<n>/'),
    'max_range_m': MAX_RANGE,
    **WHEEL_PARAMETERS,
    'publish_weights_every': Param(10, 'DDPG updates between policy_weights messages', 1, 10**6,
                                   live=True),
    'answer_timeout_s': Param(3.0, 'resend the reset after this long without an observation '
                                   '(s)', 0.1, 600.0, live=True),
    'record_bag': Param(True, 'record every topic to output_dir/bag_<n> (rosbag2 MCAP)'),
    'learn': Param(True, "false: only run episodes of agent_node's policy (evaluation), "
                         'from seeded start offsets'),
    'episodes': Param(0, 'stop after this many episodes (0: after steps)', 0, 10**6),
}


class TrainingDone(Exception):
    """Raised from a callback when the step budget is spent (ends ``spin`` cleanly)."""


def _next_bag_path(out_dir: Path) -> Path:
    index = 0
    while (out_dir / f'bag_{index}').exists():
        index += 1
    return out_dir / f'bag_{index}'


# Topic -> (message class name, QoS) for the bag; own outputs are written as they are sent.
# The map, goal, static transforms and path make a bag show the maze and the robot's way in
# Foxglove or RViz.
BAG_TOPICS = {
    '/scan': ('LaserScan', 'sensor'), '/odom': ('Odometry', 'reliable'),
    '/collision': ('Bool', 'reliable'), '/clock': ('Clock', 'reliable'),
    '/tf': ('TFMessage', 'reliable'), '/cmd_vel': ('TwistStamped', 'reliable'),
    '/' + COMMAND_TOPIC: ('TwistStamped', 'reliable'),
    '/initialpose': ('PoseWithCovarianceStamped', 'reliable'),
    '/policy_weights': ('Float32MultiArray', 'reliable'),
    '/tf_static': ('TFMessage', 'latched'), '/map': ('OccupancyGrid', 'latched'),
    '/goal_marker': ('Marker', 'latched'), '/path': ('Path', 'reliable'),
}
# Topics recorded as they arrive, with nothing else to do (the others feed the trainer).
_RECORD_ONLY = ('/clock', '/tf', '/tf_static', '/map', '/goal_marker', '/path')
_OUTPUT_TOPICS = {'command': '/' + COMMAND_TOPIC, 'initialpose': '/initialpose',
                  'policy_weights': '/policy_weights'}


class TrainerNode(transport.Node):
    """The ROS shell around :class:`TopicTrainer`."""

    def __init__(self) -> None:
        super().__init__('trainer_node')
        values = declare_parameters(self, PARAMETERS)
        config = TrainConfig.from_dict(
            {name: values[name] for name in TRAIN_PARAMETERS}
            | {'ddpg': {name.split('.', 1)[1]: values[name] for name in DDPG_PARAMETERS}})
        out_dir = Path(values['output_dir'])
        learn, episodes = values['learn'], values['episodes']
        start_poses = None if learn else StartPoses(
            config.maze, config.eval_start_noise_m, config.eval_start_noise_yaw_rad,
            config.eval_seed)
        self.trainer = TopicTrainer(config, out_dir,
                                    FeatureConfig(max_range_m=values['max_range_m'],
                                                  drive=drive_from(values)),
                                    values['publish_weights_every'], values['answer_timeout_s'],
                                    log=self.get_logger().info, learn=learn,
                                    max_episodes=episodes, start_poses=start_poses)
        on_live_change(self, {
            'publish_weights_every': lambda value: setattr(self.trainer,
                                                           'publish_weights_every', value),
            'answer_timeout_s': lambda value: setattr(self.trainer, 'answer_timeout_s', value)})
        self.bag = self._open_bag(out_dir) if values['record_bag'] else None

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
        self.create_subscription(msgs.Odometry, 'odom', self.odom_callback, reliable_qos)
        self.create_subscription(msgs.TwistStamped, 'cmd_vel', self.proposal_callback,
                                 reliable_qos)
        if self.bag is not None:
            for topic in _RECORD_ONLY:
                type_name, qos = BAG_TOPICS[topic]
                self.create_subscription(getattr(msgs, type_name), topic, self.record(topic),
                                         transport.common.qos_spec(qos))

        self.create_timer(0.1, self.tick_callback)
        self.get_logger().info(
            f'training {config.model} on {config.maze} for {config.steps} steps -> {out_dir}'
            if learn else f'running {episodes or "unlimited"} episodes on {config.maze} from '
                          f'seeded start offsets -> {out_dir}')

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
    run_node(TrainerNode, args, stop=(TrainingDone,))


if __name__ == '__main__':
    main()

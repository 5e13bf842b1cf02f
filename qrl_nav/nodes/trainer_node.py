# SPDX-License-Identifier: Apache-2.0
"""
trainer_node: DDPG over topics, with sim_node and agent_node in lockstep.

Data flow (``launch/train.launch.py``)::

    sim_node --scan, odom, collision, /clock--> agent_node, trainer_node
    agent_node --cmd_vel (TwistStamped: policy + exploration noise)--> trainer_node
    trainer_node --trainer/cmd_vel (TwistStamped) or initialpose--> sim_node
    trainer_node --policy_weights--> agent_node

This module is the ROS shell: parameters (the TrainConfig's fields and ``ddpg.*``, with
their defaults), topics and the bag. The protocol, the learning and the checkpoints are
:class:`~qrl_nav.nodes.topic_trainer.TopicTrainer`'s (see its module for the lockstep
protocol). Every message received or sent is recorded to a rosbag2 MCAP bag
``output_dir/bag_<n>``.
"""

from pathlib import Path
import time

from qrl_nav import transport
from qrl_nav.learner.checkpoint import MODEL_OPTIONS
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import DDPGConfig
from qrl_nav.mdp.features import FeatureConfig
from qrl_nav.nodes.common import declare_drive_parameters, run_node
from qrl_nav.nodes.topic_trainer import TopicTrainer
from qrl_nav.transport import msgs

COMMAND_TOPIC = 'trainer/cmd_vel'


class TrainingDone(Exception):
    """Raised from a callback when the step budget is spent (ends ``spin`` cleanly)."""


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
                               *MODEL_OPTIONS, 'reward_variant',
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
    run_node(TrainerNode, args, stop=(TrainingDone,))


if __name__ == '__main__':
    main()

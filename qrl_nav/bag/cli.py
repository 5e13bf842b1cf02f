# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""``qrl-nav bag info | recover | replay | plot``: bags from the command line."""

import argparse
import json
import os
import time

from qrl_nav import transport
from qrl_nav.bag.reader import BagReader, odom_path, recover_bag
from qrl_nav.errors import BagError


def replay(path: str | os.PathLike, *, rate: float = 1.0, fast: bool = False,
           topics: list[str] | None = None, delay_s: float = 1.0, log=print) -> int:
    """
    Republish a bag over the transport, with its recorded timing (scaled by ``rate``).

    :param path: the bag directory.
    :param rate: playback speed factor (2.0: twice as fast).
    :param fast: ignore timing and publish as fast as possible.
    :param topics: only these topics.
    :param delay_s: wait this long after creating publishers, for discovery.
    :param log: where progress lines go.
    :return: messages published.
    """
    if not fast and not rate > 0:
        raise BagError(f'--rate must be > 0, got {rate}')
    reader = BagReader(path)
    wanted = topics or list(reader.known_topics())
    missing = sorted(set(wanted) - set(reader.known_topics()))
    if missing:
        raise BagError(f'{path}: cannot replay {", ".join(missing)} (replayable: '
                       f'{", ".join(sorted(reader.known_topics()))})')
    transport.init([])
    node = transport.Node('qrl_nav_bag_player')
    publishers = {}
    for topic in wanted:
        msg_type = transport.msgs.by_type_name(reader.topics()[topic])
        publishers[topic] = node.create_publisher(msg_type, topic,
                                                  transport.common.qos_spec(reader.qos(topic)))
    published = 0
    try:
        time.sleep(delay_s)
        wall_start, bag_start = time.monotonic(), None
        for topic, timestamp_ns, msg in reader.messages(wanted):
            if not transport.ok():
                break
            bag_start = timestamp_ns if bag_start is None else bag_start
            if not fast:
                due = wall_start + (timestamp_ns - bag_start) / 1e9 / rate
                time.sleep(max(0.0, due - time.monotonic()))
            publishers[topic].publish(msg)
            published += 1
        log(f'replayed {published} messages on {len(publishers)} topics from {reader.path}')
    finally:
        node.destroy_node()
        transport.try_shutdown()
    return published


def _run_info(args: argparse.Namespace) -> int:
    info = BagReader(args.path).info()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f'Files:            {info["file"]}\n'
          f'Bag size:         {info["size_bytes"] / 1024:.1f} KiB\n'
          f'Storage id:       mcap\n'
          f'Duration:         {info["duration_s"]:.3f} s\n'
          f'Start:            {info["start_ns"] / 1e9:.3f}\n'
          f'End:              {info["end_ns"] / 1e9:.3f}\n'
          f'Messages:         {info["message_count"]}')
    for number, (topic, entry) in enumerate(sorted(info['topics'].items())):
        label = 'Topic information: ' if number == 0 else ' ' * 19
        print(f'{label}Topic: {topic} | Type: {entry["type"]} | Count: {entry["count"]}')
    for reason, count in sorted(info['skipped'].items()):
        print(f'Skipped:          {count} {reason}')
    for warning in info['warnings']:
        print(f'Warning:          {warning}')
    return 0


def _run_recover(args: argparse.Namespace) -> int:
    result = recover_bag(args.path)
    print(f'recovered {result["messages"]} messages '
          f'({", ".join(f"{t}: {n}" for t, n in result["topics"].items())}); '
          f'dropped {result["bytes_dropped"]} bytes of an incomplete chunk'
          + ''.join(f'; skipped {n} {reason}' for reason, n in result['skipped'].items()))
    return 0


def _run_replay(args: argparse.Namespace) -> int:
    if args.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    replay(args.path, rate=args.rate, fast=args.fast, topics=args.topics,
           delay_s=args.delay)
    return 0


def _run_plot(args: argparse.Namespace) -> int:
    from qrl_nav.render import plot_trajectory

    reader = BagReader(args.path)
    maze = args.maze or reader.info()['custom_data'].get('qrl_nav.maze')
    if not maze:
        raise BagError(f'{args.path}: the bag does not name its maze; pass --maze NAME')
    xy = odom_path(args.path, args.topic)
    if not xy:
        raise BagError(f'{args.path}: no messages on {args.topic}')
    out = plot_trajectory(maze, xy, args.out, title=f'{reader.path.name}: {len(xy)} odometry '
                                                    f'samples on maze {maze}')
    print(f'wrote {out}')
    return 0


def add_commands(subparsers) -> None:
    """Register ``qrl-nav bag info|recover|replay|plot`` on the ``qrl-nav`` subparsers."""
    bag = subparsers.add_parser('bag', help='inspect, recover, replay and plot MCAP bags',
                                description='rosbag2 (MCAP) bags as qrl_nav records them.')
    commands = bag.add_subparsers(dest='bag_command', required=True, metavar='COMMAND')

    info = commands.add_parser('info', help='topics, counts, duration (like ros2 bag info)')
    info.add_argument('path', help='bag directory')
    info.add_argument('--json', action='store_true', help='print the info as JSON')
    info.set_defaults(func=_run_info)

    recover = commands.add_parser(
        'recover', help='rebuild a bag cut short by a killed recorder',
        description='Keep every complete chunk, rewrite the MCAP index, summary and '
                    'metadata.yaml. At most the chunk being written at the kill is lost.')
    recover.add_argument('path', help='bag directory')
    recover.set_defaults(func=_run_recover)

    play = commands.add_parser('replay', help='republish a bag over the transport',
                               description='Publish every message again on its topic (sensor '
                                           'topics with sensor QoS), with recorded timing.')
    play.add_argument('path', help='bag directory')
    speed = play.add_mutually_exclusive_group()
    speed.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    speed.add_argument('--fast', action='store_true', help='as fast as possible')
    play.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    play.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID to publish on')
    play.add_argument('--delay', type=float, default=1.0,
                      help='seconds to wait for subscribers before publishing (default 1.0)')
    play.set_defaults(func=_run_replay)

    plot = commands.add_parser('plot', help='draw the /odom trajectory on the maze as PNG')
    plot.add_argument('path', help='bag directory')
    plot.add_argument('--out', required=True, metavar='FILE.png', help='output image')
    plot.add_argument('--maze', help="maze name (default: the bag's custom_data qrl_nav.maze)")
    plot.add_argument('--topic', default='/odom', help='odometry topic (default /odom)')
    plot.set_defaults(func=_run_plot)

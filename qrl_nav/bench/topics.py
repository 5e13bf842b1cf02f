# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Nodes over topics: lockstep steps per second and the DDS round trip, on loopback.

Each benchmark runs on its own ``ROS_DOMAIN_ID`` and Discovery Tag with the shipped
loopback Cyclone config, set for the child processes and for this process only while it
measures (:func:`scoped_environ`), so it never meets other traffic and leaves the
caller's environment as it found it.
"""

import contextlib
import math
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

from qrl_nav import transport
from qrl_nav.learner.run import machine_description
from qrl_nav.transport import common, dds, dds_msgs, msgs
from sim_node.mazes import load_maze


@contextlib.contextmanager
def scoped_environ(**values: str | None):
    """
    Set (a string) or unset (None) environment variables for a ``with`` block, then restore.

    :param values: variable names and their values inside the block
    """
    saved = {key: os.environ.get(key) for key in values}
    try:
        for key, value in values.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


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
    # Its own domain and tag, and the shipped loopback config (CYCLONEDDS_URI unset), for
    # the node processes and for this process while it measures.
    isolation = {'ROS_DOMAIN_ID': str(150 + os.getpid() % 50),
                 'QRL_NAV_DDS_TAG': f'qrl_nav_bench_lockstep_{os.getpid()}',
                 'QRL_NAV_TRANSPORT': 'dds', 'CYCLONEDDS_URI': None}
    with scoped_environ(**isolation):
        return _time_lockstep(steps, model, scan_rays, maze, max_episode_steps, timeout_s)


def _time_lockstep(steps: int, model: str, scan_rays: int, maze: str,
                   max_episode_steps: int, timeout_s: float) -> dict:
    env = dict(os.environ)
    children = [
        subprocess.Popen([sys.executable, '-m', 'sim_node.node', '--ros-args',
                          '-p', 'lockstep:=true', '-p', 'cmd_type:=twist_stamped',
                          '-p', f'scan_rays:={scan_rays}', '-p', f'maze:={maze}'], env=env),
        subprocess.Popen([sys.executable, '-m', 'qrl_nav.nodes.agent_node', '--ros-args',
                          '-p', f'policy:={model}', '-p', 'allow_untrained:=true',
                          '-p', 'lockstep:=true',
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
        transport.shutdown()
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


def _echo_main(domain: int, tag: str) -> None:
    """Child process of ``bench_round_trip``: publish every /bench_ping back on /bench_pong."""
    os.environ['ROS_DOMAIN_ID'], os.environ['QRL_NAV_DDS_TAG'] = str(domain), tag
    dds.init([])
    node = dds.Node('bench_echo')
    pong = node.create_publisher(dds_msgs.Float32MultiArray, '/bench_pong', common.RELIABLE_QOS)
    node.create_subscription(dds_msgs.Float32MultiArray, '/bench_ping', pong.publish,
                             common.RELIABLE_QOS)
    try:
        dds.spin(node)
    except common.ExternalShutdownException:
        pass
    finally:
        node.destroy_node()


def bench_round_trip(n: int = 1000, payload_floats: int = 8) -> dict:
    """
    Measure DDS round-trip latency over loopback: ping here, echo in a spawned process.

    Uses its own domain id and Discovery Tag so it never meets other traffic.

    :param n: timed round trips (after 20 warm-up ones).
    :param payload_floats: floats per ping (a Float32MultiArray, reliable QoS).
    :return: ``{'n', 'payload_bytes', 'median_us', 'p99_us', 'mean_us', 'min_us',
        'discovery_s'}``.
    """
    if dds._state.participant is not None:
        raise RuntimeError('bench_round_trip needs a process without a DDS participant '
                           '(it picks its own domain id and Discovery Tag)')
    domain = 200 + os.getpid() % 30
    tag = f'qrl_nav_bench_{os.getpid()}'
    # CYCLONEDDS_URI as it is: the loopback config is selected inside, then undone.
    with scoped_environ(ROS_DOMAIN_ID=str(domain), QRL_NAV_DDS_TAG=tag,
                        CYCLONEDDS_URI=os.environ.get('CYCLONEDDS_URI')):
        dds.select_loopback_config()
        return _time_round_trips(n, payload_floats, domain, tag)


def _time_round_trips(n: int, payload_floats: int, domain: int, tag: str) -> dict:
    import multiprocessing

    echo = multiprocessing.get_context('spawn').Process(target=_echo_main, args=(domain, tag))
    echo.start()
    dds.init([])
    node = dds.Node('bench_ping')
    replies = []
    ping = node.create_publisher(dds_msgs.Float32MultiArray, '/bench_ping', common.RELIABLE_QOS)
    node.create_subscription(dds_msgs.Float32MultiArray, '/bench_pong',
                             replies.append, common.RELIABLE_QOS)
    try:
        start = time.monotonic()
        pong = node.subscriptions[0]
        while not (ping.get_subscription_count() and pong.get_publisher_count()):
            if time.monotonic() - start > 20 or not echo.is_alive():
                raise RuntimeError('bench echo process did not appear on DDS within 20 s')
            dds.spin_once(node, 0.01)
        discovery_s = time.monotonic() - start
        samples_us = []
        for i in range(n + 20):
            replies.clear()
            msg = dds_msgs.Float32MultiArray(data=[float(i)] * payload_floats)
            sent_ns = time.perf_counter_ns()
            ping.publish(msg)
            while not replies:
                dds.spin_once(node, 1.0)
                if time.perf_counter_ns() - sent_ns > 2e9:
                    raise RuntimeError(f'no echo for ping {i} within 2 s')
            if i >= 20:
                samples_us.append((time.perf_counter_ns() - sent_ns) / 1e3)
    finally:
        node.destroy_node()
        echo.terminate()
        echo.join(5)
        dds.shutdown()
    samples_us.sort()
    return {'n': n, 'payload_bytes': len(dds.serialize(msg)),
            'median_us': statistics.median(samples_us),
            'p99_us': samples_us[min(len(samples_us) - 1, math.ceil(0.99 * len(samples_us)) - 1)],
            'mean_us': statistics.fmean(samples_us), 'min_us': samples_us[0],
            'discovery_s': discovery_s}

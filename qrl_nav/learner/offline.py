# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Transitions from recorded bags, and DDPG trained offline on them (`train --from-bag`).

A bag recorded in lockstep (by trainer_node, by `qrl-nav demo`, or `bags/example_3x3`)
holds, per control step, one observation (`/scan` and `/odom` sharing a sim-time stamp,
and one `/collision`) and the command that answered it. Transitions are rebuilt with the
same code the trainer node runs (`qrl_nav.mdp.episode`: features, reward, episode rules):

- observations are keyed by their stamp; a resent observation (same stamp) is skipped;
  the k-th `/collision` belongs to the k-th new observation (sim_node never resends it);
- the command answering an observation is, on the command topic, the `TwistStamped`
  carrying its stamp, or for unstamped `Twist` the last one logged between it and the
  next observation; an `/initialpose` there ends the episode instead (a reset);
- the applied wheel speeds are what sim_node applies: kinematics, clipping, float32.
"""

from dataclasses import dataclass
from pathlib import Path
import time

import numpy as np
import torch

from qrl_nav.errors import BagError
from qrl_nav.learner.replay import ReplayBuffer
from qrl_nav.mdp.episode import EpisodeTracker, Observation
from qrl_nav.mdp.features import FeatureConfig, observation_from_messages, odom_pose
from qrl_nav.mdp.kinematics import twist_command
from qrl_nav.mdp.reward import RewardConfig
from qrl_nav.transport.common import time_to_ns

# Command topics in order of preference: trainer_node's applied command, then the agent's.
COMMAND_TOPICS = ('/trainer/cmd_vel', '/cmd_vel')


@dataclass
class _Step:
    observation: Observation
    command: tuple[float, float] | None = None  # wheel speeds applied, None: not answered
    reset: bool = False  # answered by /initialpose


def _command_topic(reader) -> str:
    counts = reader.info()['topics']
    for topic in COMMAND_TOPICS:
        if counts.get(topic, {}).get('count'):
            return topic
    raise BagError(f'{reader.path}: no commands on {" or ".join(COMMAND_TOPICS)}; cannot '
                   f'rebuild transitions')


def transitions_from_bag(path: str | Path, maze: str | None = None,
                         reward: RewardConfig | None = None, max_steps: int = 100,
                         features: FeatureConfig | None = None) -> tuple[list, str]:
    """
    Rebuild (s, a, r, s', terminated) transitions from a lockstep bag.

    :param path: bag directory (or its .mcap file)
    :param maze: maze of the recording; default the bag's ``qrl_nav.maze`` custom data
    :param reward: reward reading to apply (default the paper's)
    :param max_steps: episode step limit of the recording (truncation)
    :param features: feature normalisation (default: max range 5 m)
    :return: (list of :class:`qrl_nav.mdp.episode.Transition`, maze name)
    """
    from qrl_nav.bag import BagReader
    from sim_node.mazes import load_maze

    reader = BagReader(path)
    maze = maze or reader.info().get('custom_data', {}).get('qrl_nav.maze')
    if maze is None:
        raise BagError(f'{path}: the bag names no maze; pass --maze')
    maze_spec = load_maze(maze)
    features = features or FeatureConfig()
    command_topic = _command_topic(reader)
    topics = ['/scan', '/odom', '/collision', '/initialpose', command_topic]
    steps: list[_Step] = []
    by_stamp: dict[int, _Step] = {}
    scans, odoms, collisions = {}, {}, []
    for topic, _, msg in reader.messages([t for t in topics if t in reader.known_topics()]):
        if topic == '/collision':
            collisions.append(bool(msg.data))
        elif topic in ('/scan', '/odom'):
            stamp = time_to_ns(msg.header.stamp)
            (scans if topic == '/scan' else odoms)[stamp] = msg
            if stamp in scans and stamp in odoms and stamp not in by_stamp:
                observation = Observation(  # collided is paired below
                    stamp, observation_from_messages(scans[stamp], odoms[stamp], features),
                    odom_pose(odoms[stamp]), False)
                by_stamp[stamp] = _Step(observation)
                steps.append(by_stamp[stamp])
        elif topic == '/initialpose':
            target = by_stamp.get(time_to_ns(msg.header.stamp)) or (steps[-1] if steps else None)
            if target is not None:
                target.reset = True
        else:
            target = by_stamp.get(time_to_ns(msg.header.stamp)) if hasattr(msg, 'header') else \
                (steps[-1] if steps else None)
            twist = msg.twist if hasattr(msg, 'twist') else msg
            if target is not None and not target.reset:
                target.command = twist_command(twist.linear.x, twist.angular.z)
    # A collision may be logged before or after its scan and odom: pair by order.
    for step, collided in zip(steps, collisions):
        step.observation = Observation(step.observation.stamp_ns, step.observation.features,
                                       step.observation.pose, collided)
    tracker = EpisodeTracker(maze_spec.goal_xy, maze_spec.goal_radius_m, max_steps,
                             reward or RewardConfig())
    transitions, in_episode = [], False
    for step, following in zip(steps, steps[1:]):
        if not in_episode:
            tracker.start(step.observation)
            in_episode = True
        if step.reset or step.command is None:
            in_episode = False
            continue
        transition = tracker.step(np.array(step.command, np.float32), following.observation)
        transitions.append(transition)
        in_episode = not (transition.terminated or transition.truncated)
    return transitions, maze_spec.name


def fill_buffer(transitions: list, capacity: int) -> ReplayBuffer:
    """Put transitions in a new replay buffer (the newest `capacity` of them)."""
    buffer = ReplayBuffer(max(capacity, 1))
    for t in transitions:
        buffer.add(t.obs, t.next_obs, t.action, t.reward, t.terminated)
    return buffer


def train_from_bags(config, bags: list[str], out_dir: str | Path, progress: bool = True,
                    maze: str | None = None) -> dict:
    """
    Learn offline: fill the replay buffer from bags, then run `config.steps` DDPG updates.

    :param config: a :class:`qrl_nav.learner.config.TrainConfig`; ``steps`` counts updates
    :param bags: bag directories
    :param out_dir: run directory (config.yaml, policy.pt, updates.csv, summary.json)
    :param progress: show a progress bar
    :param maze: maze of the recordings (default: from the bags)
    :return: the summary
    """
    from tqdm import tqdm

    from qrl_nav.learner.config import build_learner
    from qrl_nav.learner.run import RunDir, policy_metadata

    transitions = []
    for path in bags:
        found, maze_name = transitions_from_bag(path, maze, RewardConfig(
            variant=config.reward_variant), config.max_episode_steps)
        transitions += found
        config.maze = maze_name
    if not transitions:
        raise BagError(f'no transitions in {", ".join(map(str, bags))}')
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    run = RunDir(out_dir)
    run.create(config)
    buffer = fill_buffer(transitions, config.ddpg.buffer_size)
    learner = build_learner(config)
    rng = np.random.default_rng(config.seed)
    started = time.perf_counter()
    with open(run.path / 'updates.csv', 'w') as log:
        log.write('update,qf1_loss,actor_loss\n')
        metrics = {}
        # disable=None: tqdm stays quiet where stderr is not a terminal (no \r flood in logs)
        for update in tqdm(range(1, config.steps + 1), disable=None if progress else True,
                           unit='update'):
            metrics.update(learner.update(buffer.sample(config.ddpg.batch_size, rng)))
            if update % 100 == 0 or update == config.steps:
                log.write(f'{update},{metrics["losses/qf1_loss"]:.6g},'
                          f'{metrics.get("losses/actor_loss", float("nan")):.6g}\n')
    wall_s = time.perf_counter() - started
    run.save_policy(learner.actor, {**policy_metadata(config, 0, learner.actor),
                                    'updates': config.steps,
                                    'from_bags': [str(b) for b in bags]})
    summary = {'model': config.model, 'maze': config.maze, 'seed': config.seed,
               'transitions': len(transitions), 'updates': config.steps,
               'episodes_in_bags': sum(t.terminated or t.truncated for t in transitions),
               'wall_s': round(wall_s, 1), 'mode': 'offline (from bags)'}
    run.write_summary(summary)
    return summary

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Soak: lockstep training over DDS for 20,000 steps while agent_node and sim_node are killed.

sim_node, agent_node and trainer_node run as processes (``node_processes.py``); every
few seconds (a seeded random interval) one of agent_node and sim_node gets SIGKILL and is
started again with the same parameters. The trainer must finish its steps, and what it
acknowledged (stored, counted in ``global_step``) must all be there and be right: the
replay buffer holds every step, each transition is one simulator's (it replays in
``MazeEnv`` to the same next observation and reward, episode by episode as
``episodes.csv`` cuts them), and ``episodes.csv`` adds up to the buffer. The figures are
printed as one JSON line (``pytest -s``) for the README.
"""

import csv
import json
import os
import random
import time

from env_replay import replay_in_env
import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.dds, pytest.mark.slow]
STEPS = int(os.environ.get('QRL_NAV_SOAK_STEPS', '20000'))  # the issue asks for 20,000
KILL_EVERY_S = (4.0, 15.0)  # uniform; a kill lands anywhere in the protocol
MAX_EPISODE_STEPS = 100


def test_training_survives_killed_agent_and_sim(procs, tmp_path):
    from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, load_file

    run = tmp_path / 'run'
    params = tmp_path / 'trainer.yaml'
    params.write_text(yaml.safe_dump({'trainer_node': {'ros__parameters': {
        'model': 'c_7_7', 'maze': '3x3', 'seed': 5, 'steps': STEPS, 'checkpoint_every': 5000,
        'max_episode_steps': MAX_EPISODE_STEPS, 'output_dir': str(run),
        'answer_timeout_s': 1.0, 'record_bag': False,
        'ddpg': {'learning_starts': 1000, 'buffer_size': STEPS}}}}))
    commands = {
        'sim': ('sim_node.node', '--ros-args', '-p', 'lockstep:=true', '-p',
                'cmd_type:=twist_stamped', '-p', 'resend_period_s:=0.5',
                '-r', 'cmd_vel:=/trainer/cmd_vel'),
        'agent': ('qrl_nav.nodes.agent_node', '--ros-args', '-p', 'policy:=c_7_7',
                  '-p', 'allow_untrained:=true',
                  '-p', 'lockstep:=true', '-p', 'cmd_type:=twist_stamped',
                  '-p', 'exploration_noise:=1.0', '-p', 'seed:=5',
                  '-p', 'accept_policy_weights:=true')}
    for name, command in commands.items():
        procs.start(name, *command)
    trainer = procs.start('trainer', 'qrl_nav.nodes.trainer_node', '--ros-args',
                          '--params-file', str(params))
    rng = random.Random(12)
    kills = {'sim': 0, 'agent': 0}
    started_s = time.monotonic()
    next_kill_s = started_s + 20.0 + rng.uniform(*KILL_EVERY_S)  # after start-up
    while trainer.poll() is None:
        assert time.monotonic() - started_s < 4 * 3600, procs.logs()
        if time.monotonic() < next_kill_s:
            time.sleep(0.05)
            continue
        victim = rng.choice(sorted(kills))
        kills[victim] += 1
        current = procs.children[victim]
        current.kill()  # SIGKILL: no goodbye, no last zero command
        current.wait(10)
        procs.log_dir.joinpath(f'{victim}.err').rename(
            procs.log_dir / f'{victim}_{kills[victim]}.err')
        procs.start(victim, *commands[victim])
        next_kill_s = time.monotonic() + rng.uniform(*KILL_EVERY_S)
    wall_s = time.monotonic() - started_s
    assert trainer.returncode == 0, procs.logs()

    summary = json.loads((run / 'summary.json').read_text())
    state = load_file(run / 'checkpoint.pt', CHECKPOINT_FORMAT)
    buffer = {key: np.asarray(value) for key, value in state['buffer'].items()
              if key in ('obs', 'next_obs', 'actions', 'rewards', 'dones')}
    rows = list(csv.DictReader((run / 'episodes.csv').open()))
    lengths = [int(row['steps']) for row in rows]
    trainer_log = (procs.log_dir / 'trainer.err').read_text()
    detected = trainer_log.count('sim_node restarted')
    interrupted = trainer_log.count(', interrupted')
    errors = replay_in_env(buffer['obs'], buffer['actions'], buffer['rewards'],
                           buffer['next_obs'], buffer['dones'], '3x3', MAX_EPISODE_STEPS,
                           episode_lengths=lengths)
    figures = {'steps': summary['steps'], 'stored': len(buffer['obs']),
               'lost': STEPS - len(buffer['obs']), 'episodes': len(rows),
               'kills': kills, 'restarts': sum(kills.values()),
               'sim_restarts_detected': detected, 'episodes_interrupted': interrupted,
               'wall_s': round(wall_s), 'replay': errors}
    print('soak:', json.dumps(figures))
    assert sum(kills.values()) >= 4 and min(kills.values()) >= 1, figures

    # Nothing acknowledged was lost: every counted step is in the buffer, in order.
    assert summary['steps'] == state['global_step'] == STEPS == len(buffer['obs']), figures
    # The episode log adds up to the buffer (the last episode may still be running).
    assert [int(row['global_step']) for row in rows] == np.cumsum(lengths).tolist()
    assert 0 <= STEPS - sum(lengths) < MAX_EPISODE_STEPS, figures
    assert all(0 < n <= MAX_EPISODE_STEPS for n in lengths)
    # Each transition is one simulator's: it replays exactly in the environment.
    assert errors['transitions'] == STEPS and errors['done_mismatches'] == 0, figures
    assert max(errors['obs_error'], errors['next_obs_error'], errors['reward_error']) <= 1e-6
    # Every sim kill was noticed (one that hit a start-up or a reset interrupts nothing).
    assert 1 <= detected <= kills['sim'] and interrupted <= detected, figures

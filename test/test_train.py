# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""End-to-end training: a tiny run, resume after SIGKILL, evaluation and error messages."""

import csv
import json
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import torch

from qrl_nav.cli import main
from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.ddpg import flat_parameters
from qrl_nav.learner.run import cpu_model

TINY = ['--model', 'c_7_7', '--maze', '3x3', '--seed', '3', '--learning-starts', '100',
        '--checkpoint-every', '200', '--quiet']


def qrl_nav(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'qrl_nav.cli', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def replayed_evaluation(out: Path, episodes: int = 10) -> dict:
    """
    Replay the run's ten test episodes without qrl_nav.learner.evaluation.

    The run's policy acts without noise in MazeEnv built from the run's config.yaml (seeded
    start noise, as the paper's test episodes); successes are counted from ``info``, steps
    averaged over successful episodes only, standard deviations with ddof 0 (Table 1).
    """
    import numpy as np
    import yaml

    from qrl_nav.mdp.reward import RewardConfig
    from sim_node.env import MazeEnv

    config = yaml.safe_load((out / 'config.yaml').read_text())
    actor, _ = load_policy(str(out))
    env = MazeEnv(config['maze'], max_steps=config['max_episode_steps'],
                  reward=RewardConfig(variant=config['reward_variant']),
                  start_noise_m=config['eval_start_noise_m'],
                  start_noise_yaw_rad=config['eval_start_noise_yaw_rad'])
    returns, success_steps = [], []
    obs, _ = env.reset(seed=config['eval_seed'])
    for _ in range(episodes):
        total, steps, done = 0.0, 0, False
        while not done:
            with torch.no_grad():
                action = actor(torch.as_tensor(obs)[None])[0].numpy()
            obs, reward, terminated, truncated, info = env.step(
                np.clip(action, env.action_space.low, env.action_space.high))
            total, steps, done = total + reward, steps + 1, terminated or truncated
        returns.append(total)
        if info['success']:
            success_steps.append(steps)
        obs, _ = env.reset()
    env.close()
    return {'successes': len(success_steps), 'episodes': episodes,
            'reward_mean': round(float(np.mean(returns)), 4),
            'reward_std': round(float(np.std(returns)), 4),
            'steps_mean': round(float(np.mean(success_steps)), 2) if success_steps else None,
            'steps_std': round(float(np.std(success_steps)), 2) if success_steps else None}


def test_smoke_train_writes_a_complete_run(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '400', '--out', str(out)]) == 0
    for name in ('config.yaml', 'episodes.csv', 'checkpoint.pt', 'policy.pt', 'eval.json',
                 'summary.json'):
        assert (out / name).is_file(), name
    result = json.loads((out / 'eval.json').read_text())
    assert result == replayed_evaluation(out)
    assert json.loads((out / 'summary.json').read_text())['steps'] == 400
    lines = (out / 'episodes.csv').read_text().splitlines()
    assert lines[0].startswith('episode,global_step,return')
    assert len(lines) > 4
    actor, metadata = load_policy(str(out))
    assert actor.model_name == 'c_7_7' and metadata['maze'] == '3x3'
    snapshots = sorted(p.name for p in (out / 'policies').glob('policy_*.pt'))
    assert snapshots[-1] == 'policy_000400.pt' and len(snapshots) >= 2
    _, early = load_policy(str(out / 'policies' / snapshots[0]))
    assert 200 <= early['steps'] < 400
    assert main(['plot', str(out), '--out', str(tmp_path / 'curve.png')]) == 0
    assert (tmp_path / 'curve.png').stat().st_size > 1000


XEON = ('processor\t: 0\nmodel name\t: Intel(R) Xeon(R) Processor\n'
        'flags\t\t: fpu sse2 avx avx2 avx512f\n')
EPYC = 'processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2\n'


def test_a_run_records_the_cpu_type_its_floats_depend_on(tmp_path):
    # torch's kernels differ between AVX-512 and AVX2, and with them every float of a run
    assert cpu_model(XEON) == 'Intel(R) Xeon(R) Processor (AVX-512)'
    assert cpu_model(EPYC) == 'AMD EPYC (AVX2)'
    assert cpu_model('model name\t: RISC-V board\n') == 'RISC-V board'
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '200', '--no-eval', '--out', str(out)]) == 0
    assert json.loads((out / 'summary.json').read_text())['machine'].startswith(cpu_model())


def test_resume_after_sigkill_matches_an_uninterrupted_run(tmp_path):
    whole, killed = tmp_path / 'whole', tmp_path / 'killed'
    uninterrupted = qrl_nav('train', *TINY, '--steps', '1500', '--no-eval', '--out', str(whole))
    victim = qrl_nav('train', *TINY, '--steps', '1500', '--no-eval', '--out', str(killed))
    deadline = time.monotonic() + 120
    while not (killed / 'checkpoint.pt').exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    assert uninterrupted.wait(timeout=300) == 0, uninterrupted.stderr.read()
    checkpoint = torch.load(killed / 'checkpoint.pt', weights_only=False)
    assert 0 < checkpoint['global_step'] < 1500, 'kill came too late to test resuming'
    assert main(['train', '--resume', str(killed), '--no-eval', '--quiet']) == 0
    whole_actor, _ = load_policy(str(whole))
    resumed_actor, _ = load_policy(str(killed))
    assert torch.equal(flat_parameters(whole_actor), flat_parameters(resumed_actor))

    def rows(run: Path) -> list[dict]:  # every column but the wall time
        with open(run / 'episodes.csv', newline='') as handle:
            return [{k: v for k, v in row.items() if k != 'wall_s'}
                    for row in csv.DictReader(handle)]
    assert rows(whole) == rows(killed)


def test_resume_errors_are_clear(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '250', '--no-eval', '--out', str(out)]) == 0
    assert main(['train', '--resume', str(out), '--quiet', '--no-eval']) == 2
    assert 'run is finished (250 of 250 steps)' in capsys.readouterr().err
    # Trained but never evaluated (stopped before its evaluation): resuming only evaluates.
    episodes = (out / 'episodes.csv').read_text()
    assert main(['train', '--resume', str(out), '--quiet']) == 0
    assert 'is trained (250 steps); evaluating' in capsys.readouterr().out
    assert json.loads((out / 'eval.json').read_text())['episodes'] == 10
    assert (out / 'episodes.csv').read_text() == episodes
    assert main(['train', '--resume', str(out), '--quiet']) == 2
    assert 'run is finished (250 of 250 steps)' in capsys.readouterr().err
    assert main(['train', '--resume', str(out), '--model', 'q_4_3', '--steps', '300']) == 2
    assert "model='c_7_7'" in capsys.readouterr().err
    assert main(['train', *TINY, '--steps', '250', '--out', str(out)]) == 2
    assert 'already holds a run' in capsys.readouterr().err


def test_bad_names_and_files_give_one_line_errors(tmp_path, capsys):
    assert main(['train', '--model', 'x_1_2', '--steps', '10', '--out', str(tmp_path)]) == 2
    assert 'q_<qubits>_<layers>' in capsys.readouterr().err
    assert main(['train', '--maze', '7x7', '--steps', '10', '--out', str(tmp_path)]) == 2
    assert '3x3' in capsys.readouterr().err
    corrupt = tmp_path / 'policy.pt'
    corrupt.write_bytes(b'not a torch file')
    assert main(['evaluate', '--policy', str(corrupt)]) == 2
    assert 'corrupt' in capsys.readouterr().err
    bad_config = tmp_path / 'bad.yaml'
    bad_config.write_text('model: q_4_3\nlearning_rate: 0.1\n')
    assert main(['train', '--config', str(bad_config), '--out', str(tmp_path / 'r')]) == 2
    assert "config: unknown key(s) ['learning_rate']" in capsys.readouterr().err


def test_policy_of_another_architecture_is_refused(tmp_path):
    from qrl_nav.learner.checkpoint import CheckpointError, save_policy
    from qrl_nav.models.zoo import build_actor_critic
    actor, _ = build_actor_critic('q_4_3')
    path = tmp_path / 'policy.pt'
    save_policy(path, actor)
    with pytest.raises(CheckpointError, match='holds a q_4_3 policy, expected q_8_5'):
        load_policy(str(path), expected_model='q_8_5')
    payload = torch.load(path, weights_only=False)
    payload['model_name'] = 'q_8_5'
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match='do not fit q_8_5'):
        load_policy(str(path))


def test_table_pools_seeds_like_table_1(tmp_path, capsys):
    import yaml

    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.results.table import table_rows
    evals = [{'successes': 10, 'episodes': 10, 'reward_mean': 12.0, 'reward_std': 0.0,
              'steps_mean': 20.0, 'steps_std': 0.0},
             {'successes': 0, 'episodes': 10, 'reward_mean': 0.0, 'reward_std': 0.0,
              'steps_mean': None, 'steps_std': None}]
    dirs = []
    for seed, result in zip((1, 2), evals):
        run = tmp_path / f's{seed}'
        run.mkdir()
        config = TrainConfig(model='q_4_3', seed=seed).to_dict()
        (run / 'config.yaml').write_text(yaml.safe_dump(config))
        (run / 'eval.json').write_text(json.dumps(result))
        dirs.append(str(run))
    [row] = table_rows(dirs)
    assert (row['successes'], row['episodes'], row['seeds']) == (10, 20, [1, 2])
    assert row['reward_mean'] == pytest.approx(6.0) and row['reward_std'] == pytest.approx(6.0)
    assert row['steps_mean'] == 20.0 and row['steps_std'] == 0.0
    assert main(['table', *dirs]) == 0
    # one run of 10/10 and one of 0/10: the episodes correlate fully (2 trials), and the
    # reward's t interval over two seeds is 6 +- 12.71 * 6
    row = '| q_4_3 | 3x3 | 1,2 | 10/20 [0.06, 0.94] | 6.00 [-70.24, 82.24] | 20.00 +- 0.00 |'
    assert row in capsys.readouterr().out


def test_circuit_actor_output_travels_with_the_run_and_the_policy(tmp_path):
    out = tmp_path / 'run'
    assert main(['train', '--model', 'q_4_3', '--maze', '3x3', '--seed', '2', '--steps', '120',
                 '--learning-starts', '60', '--checkpoint-every', '60', '--quiet', '--no-eval',
                 '--circuit-actor-output', 'tanh', '--out', str(out)]) == 0
    actor, metadata = load_policy(str(out))
    assert actor.output == 'tanh' and metadata['circuit_actor_output'] == 'tanh'
    # A file without the key was written before the option existed: the paper's map.
    from qrl_nav.learner.checkpoint import model_options
    assert model_options({}) == {'feature_scaling': 'raw', 'circuit_actor_output': 'linear',
                                 'circuit_layer0': 'rotations', 'circuit_encoding': 'xyz'}
    # Resuming with another output map is another architecture.
    resume = main(['train', '--resume', str(out), '--steps', '240', '--quiet', '--no-eval',
                   '--circuit-actor-output', 'linear'])
    assert resume != 0


def test_circuit_options_travel_and_old_files_keep_their_circuit(tmp_path):
    """New runs default to the paper's layer 0; files without the keys stay 'rotations'."""
    from qrl_nav.errors import ConfigError
    from qrl_nav.learner.checkpoint import CHECKPOINT_FORMAT, POLICY_FORMAT, atomic_save, load_file
    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.learner.trainer import Trainer

    out = tmp_path / 'run'
    assert main(['train', '--model', 'q_4_3', '--maze', '3x3', '--steps', '120',
                 '--learning-starts', '60', '--checkpoint-every', '60', '--quiet', '--no-eval',
                 '--circuit-encoding', 'x', '--out', str(out)]) == 0
    actor, metadata = load_policy(str(out))
    assert (actor.circuit.layer0, actor.circuit.encoding) == ('entangled', 'x')
    assert (metadata['circuit_layer0'], metadata['circuit_encoding']) == ('entangled', 'x')
    assert main(['train', '--resume', str(out), '--steps', '240', '--quiet', '--no-eval',
                 '--circuit-layer0', 'rotations']) != 0
    # the same run as if written before the options existed: keys removed from both files
    for name, section, fmt in (('policy.pt', 'metadata', POLICY_FORMAT),
                               ('checkpoint.pt', 'config', CHECKPOINT_FORMAT)):
        payload = torch.load(out / name, weights_only=False)
        for key in ('circuit_layer0', 'circuit_encoding'):
            del payload[section][key]
        atomic_save(payload, out / name)
        assert load_file(out / name, fmt)[section]['circuit_layer0'] == 'rotations'
    old_actor, _ = load_policy(str(out))
    assert (old_actor.circuit.layer0, old_actor.circuit.encoding) == ('rotations', 'xyz')
    trainer = Trainer.resume(out, steps=240)
    assert (trainer.config.circuit_layer0, trainer.config.circuit_encoding) == \
        ('rotations', 'xyz')
    assert trainer.learner.actor.circuit.layer0 == 'rotations'
    with pytest.raises(ConfigError, match=r"circuit_layer0: 'ring'.*'entangled', 'rotations'"):
        TrainConfig(circuit_layer0='ring')


def test_evaluate_checkpoints_scores_every_kept_actor(tmp_path, capsys):
    out = tmp_path / 'run'
    assert main(['train', *TINY, '--steps', '400', '--no-eval', '--out', str(out)]) == 0
    capsys.readouterr()
    kept = sorted((out / 'policies').glob('policy_*.pt'))
    assert len(kept) >= 2
    assert main(['evaluate', '--run', str(out), '--checkpoints', '--episodes', '2',
                 '--json']) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [row['global_step'] for row in rows] == [int(p.stem.split('_')[1]) for p in kept]
    assert (out / 'checkpoint_evals.csv').read_text().count('\n') == len(kept) + 1
    # The last kept actor is the final policy: the same score as evaluating the run.
    assert main(['evaluate', '--run', str(out), '--episodes', '2', '--json']) == 0
    final = json.loads(capsys.readouterr().out)
    assert {k: final[k] for k in ('successes', 'reward_mean')} == \
        {k: rows[-1][k] for k in ('successes', 'reward_mean')}
    assert main(['evaluate', '--policy', 'c_256_256_3x3', '--checkpoints']) == 2


@pytest.mark.parametrize('name', ['c_256_256_3x3', 'q_8_5_3x3', 'q_8_5_4x4', 'q_8_5_5x5'])
def test_shipped_policies_reach_the_goal_above_t2(name, capsys):
    from qrl_nav.learner.checkpoint import shipped_policies
    from qrl_nav.mdp.reward import THRESHOLDS
    assert name in shipped_policies()
    assert main(['evaluate', '--policy', name, '--episodes', '3', '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['successes'] == 3
    assert result['reward_mean'] > THRESHOLDS[result['maze']][1]


def test_progress_bar_stays_out_of_a_log_file(tmp_path):
    """Without a terminal (a pipe, a file), no progress bar: no carriage-return flood."""
    args = [arg for arg in TINY if arg != '--quiet']
    process = qrl_nav('train', *args, '--steps', '300', '--no-eval',
                      '--out', str(tmp_path / 'run'))
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    assert '\r' not in stdout + stderr and 'step/s' not in stderr
    assert 'trained 300 steps' in stdout

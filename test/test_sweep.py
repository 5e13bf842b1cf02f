# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav sweep`` on a local Ray, and its sweep files.

Killed mid-way and resumed, a sweep ends where ``qrl-nav train`` ends; a failing run is
reported without stopping the others; sweep files are validated before anything runs.
"""

import contextlib
import csv
import ipaddress
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
import yaml

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.sweep.spec import load_sweep
from qrl_nav.sweep.state import SWEEP_LOCK, FileLock, LockBusy, lock_held, run_phase

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / 'config' / 'sweeps' / 'tiny.yaml'  # c_7_7, q_4_3 x 3x3 x seeds 1, 2; 400 steps
RUNS = ('c_7_7_3x3_s1', 'c_7_7_3x3_s2', 'q_4_3_3x3_s1', 'q_4_3_3x3_s2')
STACKED = ('q_4_3_3x3_s1', 'q_4_3_3x3_s2')


def qrl_nav(*args: str, **options) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'qrl_nav.cli', *args], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **options)


def tiny_config(model: str) -> dict:
    """Return the tiny sweep's TrainConfig keys of a model (written here, not by the sweep)."""
    return {'model': model, 'maze': '3x3', 'steps': 400, 'checkpoint_every': 100,
            'eval_episodes': 2, 'ddpg': {'learning_starts': 100}}


# --- what the processes of a sweep bind ----------------------------------------------
def session_pids(session: int) -> list[int]:
    pids = []
    for entry in Path('/proc').iterdir():
        try:
            fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == session:  # fields after the name: state, ppid, pgrp, session
            pids.append(int(entry.name))
    return pids


def _address(hex_address: str) -> ipaddress._BaseAddress:
    raw = bytes.fromhex(hex_address)
    # /proc/net stores addresses as 32-bit words in host (little-endian) order
    words = b''.join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    address = ipaddress.ip_address(words)
    return getattr(address, 'ipv4_mapped', None) or address


def sockets_of(pids: list[int]) -> list[tuple[str, str, str, int, str]]:
    """Return every TCP and UDP socket of the processes: (protocol, state, ip, port, peer)."""
    inodes = set()
    for pid in pids:
        try:
            for fd in os.listdir(f'/proc/{pid}/fd'):
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
                if target.startswith('socket:['):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for protocol in ('tcp', 'tcp6', 'udp', 'udp6'):
        for line in Path(f'/proc/net/{protocol}').read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                (local, port), (remote, _) = (f.split(':') for f in fields[1:3])
                found.append((protocol, fields[3], str(_address(local)), int(port, 16),
                              str(_address(remote))))
    return found


# --- comparing runs ------------------------------------------------------------------
def rows(run: Path) -> list[dict]:
    """Every column of episodes.csv but wall_s (wall time)."""
    with open(run / 'episodes.csv', newline='') as handle:
        return [{key: value for key, value in row.items() if key != 'wall_s'}
                for row in csv.DictReader(handle)]


def scalars(run: Path) -> dict[str, list[tuple[int, float]]]:
    """TensorBoard's view of a run's events (purges applied), speed left out."""
    events = EventAccumulator(str(run), size_guidance={'scalars': 0})
    events.Reload()
    return {tag: [(event.step, event.value) for event in events.Scalars(tag)]
            for tag in events.Tags()['scalars'] if tag != 'charts/SPS'}


def assert_same_run(ours: Path, reference: Path) -> None:
    assert rows(ours) == rows(reference), ours.name
    for name in ('eval.json', 'policy.pt'):
        assert (ours / name).read_bytes() == (reference / name).read_bytes(), (ours, name)
    policies = sorted(p.name for p in (reference / 'policies').iterdir())
    assert sorted(p.name for p in (ours / 'policies').iterdir()) == policies
    for name in policies:
        assert (ours / 'policies' / name).read_bytes() == \
            (reference / 'policies' / name).read_bytes(), (ours, name)
    expected = scalars(reference)
    assert expected['charts/episodic_return'] and expected['losses/qf1_loss']
    assert scalars(ours) == expected, ours.name
    # the sweep scored the kept actors while they were on its disk, as evaluate does
    assert main(['evaluate', '--run', str(reference), '--checkpoints', '--episodes', '2',
                 '--json']) == 0
    assert (ours / 'checkpoint_evals.csv').read_text() == \
        (reference / 'checkpoint_evals.csv').read_text(), ours.name
    assert len((ours / 'checkpoint_evals.csv').read_text().splitlines()) == 1 + len(policies)


def train_references(reference: Path) -> None:
    """Train the tiny sweep's runs with plain `qrl-nav train`: q_4_3 stacked, c_7_7 alone."""
    reference.mkdir()
    for model, seeds in (('q_4_3', ['--seeds', '1', '2']), ('c_7_7', ['--seed', '1']),
                         ('c_7_7', ['--seed', '2'])):
        config = reference / f'{model}.yaml'
        config.write_text(yaml.safe_dump(tiny_config(model)))
        prefix = reference / (f'{model}_3x3' if '--seeds' in seeds else
                              f'{model}_3x3_s{seeds[1]}')
        assert main(['train', '--config', str(config), *seeds, '--out', str(prefix),
                     '--quiet']) == 0


def stopped(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


def raylet_environ(pids: list[int]) -> dict[str, str]:
    """Return the environment of the raylet among ``pids`` (empty if none)."""
    for pid in pids:
        try:
            if b'raylet' not in Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')[0]:
                continue
            entries = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
        except OSError:
            continue
        return dict(e.decode().split('=', 1) for e in entries if b'=' in e)
    return {}


def trainer_pids(out: Path) -> set[int]:
    """Return the pids of the trainers the sweep's run locks name."""
    pids = set()
    for run in RUNS:
        try:
            pids.add(json.loads((out / run / 'run.lock').read_text()).get('trainer_pid'))
        except (OSError, ValueError):
            continue  # no lock, or one being rewritten
    return pids - {None}


def logged_steps(run: Path) -> int:
    """Return the global step of a run's last logged episode (0 before the first)."""
    try:
        rows = (run / 'episodes.csv').read_text().splitlines()
    except FileNotFoundError:
        return 0
    return int(rows[-1].split(',')[1]) if len(rows) > 1 and rows[-1].count(',') > 1 else 0


def kill_mid_way(out: Path) -> tuple[list[tuple], dict[str, str]]:
    """
    Start the tiny sweep, SIGKILL it once the stacked q_4_3 seeds are past a checkpoint.

    c_7_7 runs first (the sweep file's order), so it is mostly done by then, and the
    q_4_3 seeds resume one by one.

    :return: the sockets its processes had open just before, and its raylet's environment
    """
    sweep = qrl_nav('sweep', str(TINY), '--out', str(out), start_new_session=True)
    try:
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and sweep.poll() is None:
            if any(run_phase(out / run) == 'partial' and logged_steps(out / run) < 300
                   for run in STACKED):  # 100 steps and the final test still to go
                break
            time.sleep(0.02)
        assert sweep.poll() is None, sweep.stdout.read()
        trainers = trainer_pids(out)
        # Freeze them at once: a fast machine finishes the 400 steps while the sockets are
        # read, and a stopped trainer still gets its PR_SET_PDEATHSIG's SIGKILL.
        for pid in trainers:
            os.kill(pid, signal.SIGSTOP)
        assert 'partial' in {run_phase(out / run) for run in STACKED}
        sockets = sockets_of(session_pids(sweep.pid))
        raylet = raylet_environ(session_pids(sweep.pid))
        sweep.send_signal(signal.SIGKILL)  # the sweep alone: what it started must follow
        sweep.wait()
        deadline = time.monotonic() + 20
        while not all(map(stopped, trainers)) and time.monotonic() < deadline:
            # A stopped trainer can be continued before its parent's death kills it (seen
            # as T -> R -> Z): stop it again at once, so it cannot finish its run meanwhile.
            for pid in trainers:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGSTOP)
            time.sleep(0.005)
        assert trainers and all(map(stopped, trainers)), f'trainers {trainers} outlived it'
    finally:
        try:
            os.killpg(sweep.pid, signal.SIGKILL)  # Ray's agents take a minute to notice
        except ProcessLookupError:
            pass
    return sockets, raylet


def test_killed_sweep_resumes_to_what_train_writes(tmp_path, capsys):
    out = tmp_path / 'sweep'
    sockets, raylet = kill_mid_way(out)
    # No memory monitor: it would kill the sweep's tasks for other processes' memory.
    assert raylet.get('RAY_memory_monitor_refresh_ms') == '0', sorted(raylet)[:20]
    # Ray listened, and talked, on loopback only (0A: LISTEN; a peer of 0.0.0.0: none).
    assert any(state == '0A' for _, state, _, _, _ in sockets), sockets
    for socket in sockets:
        protocol, state, local, port, peer = socket
        if state == '0A' or (protocol.startswith('udp') and port):
            assert ipaddress.ip_address(local).is_loopback, socket
        assert ipaddress.ip_address(peer).is_loopback or peer in ('0.0.0.0', '::'), socket
    phases = {run: run_phase(out / run) for run in STACKED}
    assert 'partial' in phases.values(), phases
    # The Ray workers holding run locks die when their raylet notices the driver gone:
    # seconds on a loaded machine. The kernel then drops the locks; none may stay held.
    deadline = time.monotonic() + 60
    while any(lock_held(out / run / 'run.lock') for run in RUNS) and \
            time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(lock_held(out / run / 'run.lock') for run in RUNS)
    assert main(['sweep', '--status', str(out), '--json']) == 0
    progress = json.loads(capsys.readouterr().out)
    assert progress['sweep_running'] is False and progress['running'] == 0
    assert progress['done'] + progress['left'] == 4

    resumed = qrl_nav('sweep', str(TINY), '--out', str(out))
    train_references(tmp_path / 'reference')  # meanwhile
    output = resumed.communicate(timeout=300)[0]
    assert resumed.returncode == 0, output
    assert '\r' not in output  # not a terminal: plain lines
    assert f'{out}: 4/4 done, 0 failed' in output and 'overhead: Ray start' in output
    for run in RUNS:
        assert_same_run(out / run, tmp_path / 'reference' / run)
        assert not (out / run / 'run.lock').exists()
    assert '--seeds 1 2' in (out / 'q_4_3_3x3_s1' / 'train.log').read_text()  # stacked first
    state = json.loads((out / 'sweep.json').read_text())
    assert {run['state'] for run in state['runs'].values()} == {'done'}
    assert state['sessions'][-1]['ray_start_s'] > 0
    capsys.readouterr()
    assert main(['sweep', str(TINY), '--out', str(out)]) == 0
    assert 'all 4 runs are done' in capsys.readouterr().out


def test_failing_run_is_reported_and_the_others_finish(tmp_path, capsys):
    spec = tmp_path / 'two.yaml'
    spec.write_text(yaml.safe_dump({'models': ['c_7_7'], 'mazes': ['3x3'], 'seeds': [1, 2],
                                    'steps': 200, 'overrides': {
                                        'checkpoint_every': 100, 'eval_episodes': 2,
                                        'ddpg': {'learning_starts': 100}}}))
    out = tmp_path / 'sweep'
    config = tmp_path / 'cell.yaml'
    config.write_text(yaml.safe_dump({**tiny_config('c_7_7'), 'steps': 200}))
    # seed 1: trained, killed before its evaluation; seed 2: a corrupt checkpoint
    assert main(['train', '--config', str(config), '--seed', '1', '--no-eval', '--quiet',
                 '--out', str(out / 'c_7_7_3x3_s1')]) == 0
    episodes = (out / 'c_7_7_3x3_s1' / 'episodes.csv').read_text()
    broken = out / 'c_7_7_3x3_s2'
    broken.mkdir()
    seed_2 = yaml.safe_load((out / 'c_7_7_3x3_s1' / 'config.yaml').read_text()) | {'seed': 2}
    (broken / 'config.yaml').write_text(yaml.safe_dump(seed_2))
    (broken / 'checkpoint.pt').write_bytes(b'half a checkpoint')

    with FileLock(out / SWEEP_LOCK).acquire():  # one sweep per directory
        assert main(['sweep', str(spec), '--out', str(out)]) == 2
    assert 'is being swept already' in capsys.readouterr().err

    result = subprocess.run([sys.executable, '-m', 'qrl_nav.cli', 'sweep', str(spec), '--out',
                             str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'FAILED c_7_7_3x3_s2:' in result.stdout and 'corrupt' in result.stdout
    assert '1/2 done, 1 failed' in result.stdout
    evaluated = out / 'c_7_7_3x3_s1'
    assert json.loads((evaluated / 'eval.json').read_text())['episodes'] == 2
    assert (evaluated / 'episodes.csv').read_text() == episodes
    assert 'is trained (200 steps); evaluating' in (evaluated / 'train.log').read_text()
    state = json.loads((out / 'sweep.json').read_text())
    assert state['runs']['c_7_7_3x3_s2']['state'] == 'failed'
    assert 'corrupt' in state['runs']['c_7_7_3x3_s2']['error']
    assert main(['sweep', '--status', str(out)]) == 0
    status = capsys.readouterr().out
    assert '1/2 done, 0 running, 1 failed, 0 left' in status
    assert 'FAILED c_7_7_3x3_s2' in status and 'no sweep running' in status

    # A run of other settings in the directory is refused before anything runs.
    seed_2['ddpg']['learning_starts'] = 50
    (broken / 'config.yaml').write_text(yaml.safe_dump(seed_2))
    assert main(['sweep', str(spec), '--out', str(out)]) == 2
    assert 'holds a run with other settings than' in capsys.readouterr().err


HOLDER = """
import subprocess, sys
from qrl_nav.sweep.state import FileLock
lock = FileLock(sys.argv[1]).acquire()
child = subprocess.Popen(['sleep', '60'], pass_fds=[lock.fd],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
print(child.pid, flush=True)  # the task exits; its trainer, holding the lock, lives on
"""


def test_a_run_lock_has_one_holder_until_its_last_process_dies(tmp_path):
    path = tmp_path / 'run.lock'
    holder = subprocess.run([sys.executable, '-c', HOLDER, str(path)], capture_output=True,
                            text=True, check=True, timeout=60)
    trainer = int(holder.stdout)  # the task is gone, its trainer still writes
    try:
        assert lock_held(path)
        with pytest.raises(LockBusy, match='run.lock is held by {"pid": '):
            FileLock(path).acquire(wait_s=0.3)
    finally:
        os.kill(trainer, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while lock_held(path) and time.monotonic() < deadline:
        time.sleep(0.05)
    with FileLock(path).acquire(wait_s=1.0):  # the dead leave no stale lock
        assert json.loads(path.read_text())['pid'] == os.getpid()
        assert lock_held(path)
    assert not lock_held(path)


def test_table1_sweep_is_the_papers_grid():
    from qrl_nav.models.zoo import PAPER_MODELS
    spec = load_sweep(REPO / 'config' / 'sweeps' / 'table1.yaml')
    assert spec.models == PAPER_MODELS and spec.maze_labels == ('3x3', '4x4', '5x5')
    assert spec.seeds == (1, 2, 3) and spec.steps == 120_000 and spec.overrides == {}
    assert len(spec.runs()) == 117 and spec.runs()[0].name == 'q_4_3_3x3_s1'


GOOD = {'models': ['q_4_3'], 'mazes': ['3x3'], 'seeds': [1], 'steps': 100}


@pytest.mark.parametrize('change, message', [
    ({'model': ['q_4_3']}, "unknown key(s) ['model']; allowed: ['description', 'models'"),
    ({'steps': None}, 'steps: None is not a whole number'),
    ({'steps': 0}, 'steps: 0 is below the minimum 1'),
    ({'seeds': [1, True]}, 'seeds: True is not a whole number'),
    ({'seeds': [2, 2]}, 'seeds: repeated seeds in [2, 2]'),
    ({'models': ['q_4_3', 'x_1_2']}, "models: model 'x_1_2': unknown model name"),
    ({'models': 'q_4_3'}, "models: expected a non-empty list, got 'q_4_3'"),
    ({'mazes': ['3x3', '9x9']}, "mazes: unknown maze '9x9'"),
    ({'overrides': {'seed': 3}}, 'overrides.seed: set by the grid'),
    ({'overrides': {'learning_rate': 0.1}}, "overrides: unknown key 'learning_rate'; allowed:"),
    ({'overrides': {'checkpoint_every': '5k'}}, "overrides.checkpoint_every: '5k' is not a "
                                                'int'),
    ({'overrides': {'ddpg': {'tau': 'fast'}}}, "overrides.ddpg.tau: 'fast' is not a float"),
    ({'overrides': {'ddpg': {'lr': 1}}}, "overrides.ddpg: unknown key 'lr'; allowed: ['gamma'"),
    ({'overrides': {'ddpg': {'tau': 2.0}}}, 'overrides: ddpg.tau: 2.0 is outside [0, 1]'),
    ({'overrides': {'reward_variant': 'best'}}, "overrides: reward_variant: 'best' is not one "
                                                "of ['progress'"),
])
def test_sweep_file_errors_name_the_file_the_key_and_the_allowed(tmp_path, change, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({**GOOD, **change}))
    with pytest.raises(ConfigError) as error:
        load_sweep(path)
    assert str(error.value).startswith(f'{path}: ')
    assert message in str(error.value)


def test_missing_keys_and_a_non_mapping_are_named(tmp_path, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text('models: [c_7_7]\n')
    assert main(['sweep', str(path), '--out', str(tmp_path / 'out')]) == 2
    assert "missing key(s) ['mazes', 'seeds', 'steps']" in capsys.readouterr().err
    path.write_text('- c_7_7\n')
    assert main(['sweep', str(path), '--out', str(tmp_path / 'out')]) == 2
    assert 'expected a mapping with keys' in capsys.readouterr().err
    assert main(['sweep', '--status', str(tmp_path)]) == 2
    assert 'no sweep.json (not a sweep directory)' in capsys.readouterr().err


def test_a_started_sweep_is_continued_only_by_its_own_commit(tmp_path, capsys):
    from qrl_nav.sweep.task import code_version
    if code_version() is None:
        pytest.skip('the checkout is not a git repository: its commit is unknown')
    out = tmp_path / 'sweep'
    (out / 'q_4_3_3x3_s1').mkdir(parents=True)
    (out / 'q_4_3_3x3_s1' / 'eval.json').write_text('{}')  # a finished run of the grid
    (out / 'sweep.json').write_text(json.dumps({'sessions': [], 'code': 'f00d' * 10}))
    assert main(['sweep', str(TINY), '--out', str(out)]) == 2
    error = capsys.readouterr().err
    assert f'were trained by code {"f00d" * 10}' in error
    assert f'git worktree add --detach ../sweep-code {"f00d" * 10}' in error
    assert json.loads((out / 'sweep.json').read_text())['code'] == 'f00d' * 10  # untouched


def test_code_version_ignores_results_and_docs_but_not_code(tmp_path):
    from qrl_nav.sweep.task import code_version

    def git(*args: str) -> None:
        subprocess.run(['git', '-C', str(tmp_path), *args], check=True, capture_output=True)

    (tmp_path / 'qrl_nav').mkdir()
    (tmp_path / 'docs' / 'results').mkdir(parents=True)
    (tmp_path / 'qrl_nav' / 'x.py').write_text('A = 1\n')
    (tmp_path / 'docs' / 'results' / 'sweep.json').write_text('{}\n')
    (tmp_path / 'README.md').write_text('# x\n')
    git('init', '-q')
    git('add', '.')
    git('-c', 'user.name=t', '-c', 'user.email=t@t', 'commit', '-qm', 'x')
    clean = code_version(tmp_path)
    assert clean and '+dirty' not in clean
    (tmp_path / 'docs' / 'results' / 'sweep.json').write_text('{"sessions": []}\n')
    (tmp_path / 'README.md').write_text('# y\n')
    assert code_version(tmp_path) == clean  # a running sweep's results, an edited page
    (tmp_path / 'qrl_nav' / 'x.py').write_text('A = 2\n')
    assert code_version(tmp_path).startswith(f'{clean}+dirty-')


def test_stale_locks_of_finished_runs_are_cleared_held_ones_kept(tmp_path, capsys):
    out = tmp_path / 'sweep'
    for run in RUNS:
        (out / run).mkdir(parents=True)
        (out / run / 'eval.json').write_text('{}')  # every run finished
    (out / RUNS[0] / 'run.lock').write_text('{"pid": 1}\n')  # its task was killed late
    held = FileLock(out / RUNS[1] / 'run.lock').acquire()
    try:
        assert main(['sweep', str(TINY), '--out', str(out)]) == 0
        assert 'all 4 runs are done' in capsys.readouterr().out
        assert not (out / RUNS[0] / 'run.lock').exists()
        assert (out / RUNS[1] / 'run.lock').exists()  # a live holder's lock stays
    finally:
        held.release()


@pytest.mark.parametrize('name, models', [
    ('claims', ('q_8_5', 'c_256_256', 'q_8_3', 'c_16_16')),
    ('followon', ('h_4_5', 'q_4_5', 'h_8_5')),
])
def test_claims_sweeps_are_table1s_settings_for_seeds_4_to_20(name, models):
    spec = load_sweep(REPO / 'config' / 'sweeps' / f'{name}.yaml')
    table1 = load_sweep(REPO / 'config' / 'sweeps' / 'table1.yaml')
    assert spec.models == models
    assert spec.seeds == tuple(range(4, 21)) and len(spec.runs()) == 17 * 3 * len(models)
    assert spec.order == 'seeds' and spec.stack == 3
    for model in spec.models:  # the same TrainConfig as Table 1's, but for the seed
        for maze in spec.mazes:
            assert spec.config_dict(model, maze, 4) == table1.config_dict(model, maze, 4)


def test_seed_order_gives_every_cell_a_round_before_the_next(tmp_path):
    from qrl_nav.sweep.driver import plan, write_configs

    path = tmp_path / 'grid.yaml'
    path.write_text(yaml.safe_dump({'models': ['q_4_3', 'c_7_7'], 'mazes': ['3x3', '4x4'],
                                    'seeds': [1, 2, 3, 4, 5], 'steps': 100, 'order': 'seeds',
                                    'stack': 2}))
    spec, out = load_sweep(path), tmp_path / 'out'
    (out / 'q_4_3_3x3_s3').mkdir(parents=True)
    (out / 'q_4_3_3x3_s3' / 'eval.json').write_text('{}')  # done: its round-mate runs alone
    (out / 'c_7_7_4x4_s1').mkdir(parents=True)
    (out / 'c_7_7_4x4_s1' / 'checkpoint.pt').write_text('')  # partial: no stacking
    tasks, runs = plan(spec, out, write_configs(spec, out), None, stack=True)
    planned = [[run['name'] for run in task['runs']] for task in tasks]
    assert planned == [
        ['q_4_3_3x3_s1', 'q_4_3_3x3_s2'], ['c_7_7_3x3_s1', 'c_7_7_3x3_s2'],
        ['q_4_3_4x4_s1', 'q_4_3_4x4_s2'], ['c_7_7_4x4_s1'], ['c_7_7_4x4_s2'],
        ['q_4_3_3x3_s4'], ['c_7_7_3x3_s3', 'c_7_7_3x3_s4'],
        ['q_4_3_4x4_s3', 'q_4_3_4x4_s4'], ['c_7_7_4x4_s3', 'c_7_7_4x4_s4'],
        ['q_4_3_3x3_s5'], ['c_7_7_3x3_s5'], ['q_4_3_4x4_s5'], ['c_7_7_4x4_s5']]
    assert [task['stacked'] for task in tasks[:5]] == [True, True, True, False, False]
    assert runs['q_4_3_3x3_s3']['state'] == 'done' and runs['q_4_3_3x3_s4']['group'] == 1
    path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()), 'order': 'mazes'}))
    tasks, _ = plan(load_sweep(path), out, write_configs(spec, out), None, stack=True)
    assert [[run['name'] for run in task['runs']] for task in tasks][:3] == [
        ['q_4_3_3x3_s1', 'q_4_3_3x3_s2'], ['q_4_3_3x3_s4'], ['q_4_3_3x3_s5']]


@pytest.mark.parametrize('change, message', [
    ({'order': 'random'}, "order: 'random' is not one of ['mazes', 'seeds']"),
    ({'stack': 0}, 'stack: 0 is below the minimum 1'),
    ({'stack': 'all'}, "stack: 'all' is not a whole number"),
])
def test_order_and_stack_errors_name_the_key(tmp_path, change, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({**GOOD, **change}))
    with pytest.raises(ConfigError, match=message.replace('[', r'\[').replace(']', r'\]')):
        load_sweep(path)


def test_progress_says_measuring_rather_than_zero_steps_per_s():
    from qrl_nav.sweep.report import format_progress
    base = {'done': 1, 'running': 2, 'failed': 0, 'left': 3, 'total': 6, 'eta_s': None}
    assert '| steps/s measuring |' in format_progress({**base, 'steps_per_s': None})
    assert '| 351 steps/s |' in format_progress({**base, 'steps_per_s': 351.2})
    finished = format_progress({**base, 'running': 0, 'left': 0, 'steps_per_s': 0.0})
    assert finished.endswith('| finished')

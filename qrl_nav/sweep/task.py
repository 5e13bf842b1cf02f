# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
One Ray task of a sweep: a run, or the seeds of a run stacked in one process.

:func:`run_task` is what a Ray worker executes. It locks its run directories, reads each
run's phase from disk (:func:`qrl_nav.sweep.state.run_phase`) and starts ``qrl-nav train``
as a child process of the same interpreter, so a crash costs one run, every run gets its
own process (and CPU), and the code that trains is the sweep's checkout (its source root
is put first on the child's PYTHONPATH; cwd is never on its path; the task refuses to
start a run when its checkout is at another commit than the sweep's):

| phase | command |
|---|---|
| new, one seed | ``train --config <out>/configs/<model>_<maze>.yaml --seed S --out DIR`` |
| new, stacked seeds | ``train --config ... --seeds S1 S2 ... --out <out>/<model>_<maze>`` |
| partial | ``train --resume DIR`` (a trained, unevaluated run is only evaluated) |
| done, kept actors unscored | ``evaluate --run DIR --checkpoints --episodes <eval_episodes>`` |

The last row writes ``checkpoint_evals.csv`` (the test of every kept actor, which
``qrl-nav table --steadiness`` reads) while the run's ``policies/`` are still on the disk
that trained it: kept actors are not results to commit, and a session that ends takes them.

Seeds of a stacked task that are not all new run one after another, each resumed alone;
single and stacked runs are bit-identical, so this changes no result.

The child dies with the task: it sets Linux's PR_SET_PDEATHSIG (SIGKILL) before
exec'ing ``qrl-nav``, and exits if the task is already gone. It inherits the run locks,
which the kernel releases only once both are dead, so a run directory never has two
writers. Its output (stdout and stderr) goes to ``train.log`` in each of its runs.
"""

from collections import deque
import hashlib
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

import yaml

from qrl_nav.sweep.state import FileLock, LockBusy, run_phase, stale_files

LOCK_WAIT_S = 60.0
"""How long a task waits for a run's lock (a killed sweep's trainers are dying)."""

DEFAULT_EVAL_EPISODES = 10
"""Test episodes per kept actor when a run's config does not say (Table 1's number)."""

TAIL_LINES = 15
"""Lines of a failed run's log in its error report."""

LOG_NAME = 'train.log'
SCORES_NAME = 'checkpoint_evals.csv'

# Runs as `python -c LAUNCHER <task pid> -m qrl_nav.cli ...`: PR_SET_PDEATHSIG (1) = SIGKILL
# (9) survives the exec, so the trainer dies with the task; a task already dead between
# fork and prctl would leave an orphan, so the launcher checks its parent first.
LAUNCHER = (
    'import ctypes, os, sys\n'
    "if sys.platform.startswith('linux'):\n"
    '    ctypes.CDLL(None, use_errno=True).prctl(1, 9)\n'
    '    if os.getppid() != int(sys.argv[1]):\n'
    '        os._exit(70)\n'
    'os.execv(sys.executable, [sys.executable, *sys.argv[2:]])\n')


NOT_CODE = ('docs', '*.md')
"""Paths whose changes do not change what a run computes (see :func:`code_version`)."""


def source_root() -> Path:
    """Return the directory that holds the ``qrl_nav`` package this process imported."""
    return Path(__file__).resolve().parents[2]


def code_version(root: Path | None = None) -> str | None:
    """
    Name the code of a checkout: its git commit, plus a hash of uncommitted changes.

    Changes under ``docs/`` and to Markdown files are not code: a sweep writing its results
    into ``docs/results`` of the checkout it runs from leaves that checkout's code as it was.

    :return: e.g. ``'3f2a...'`` or ``'3f2a...+dirty-1c0e9b2a'``; None outside git
    """
    root = root or source_root()

    def git(*args: str) -> str:
        return subprocess.run(['git', '-C', str(root), *args], capture_output=True,
                              check=True, text=True, timeout=30).stdout

    try:
        commit = git('rev-parse', 'HEAD').strip()
        diff = git('diff', 'HEAD', '--', '.', *(f':(exclude){path}' for path in NOT_CODE))
    except (OSError, subprocess.SubprocessError):
        return None
    if not diff:
        return commit
    return f'{commit}+dirty-{hashlib.sha1(diff.encode()).hexdigest()[:8]}'


def commands(task: dict, phases: dict[str, str]) -> list[tuple[list[dict], list[str]]]:
    """
    Plan the child processes of a task from its runs' phases.

    :param task: the task (see :func:`run_task`)
    :param phases: run name -> phase, for the runs not done
    :return: (runs, ``qrl-nav`` arguments) per process, in order
    """
    todo = [run for run in task['runs'] if run['name'] in phases]
    if task['stacked'] and len(todo) > 1 and all(phases[r['name']] == 'new' for r in todo):
        seeds = [str(run['seed']) for run in todo]
        return [(todo, ['train', '--config', task['config'], '--seeds', *seeds,
                        '--out', task['prefix'], '--quiet'])]
    planned = []
    for run in todo:
        if phases[run['name']] == 'partial':
            planned.append(([run], ['train', '--resume', run['dir'], '--quiet']))
        else:
            planned.append(([run], ['train', '--config', task['config'], '--seed',
                                    str(run['seed']), '--out', run['dir'], '--quiet']))
    return planned


def clear_attempt(run_dir: Path) -> None:
    """Remove what an attempt killed before its first checkpoint wrote (train.log stays)."""
    for path in stale_files(run_dir):
        path.unlink()
    shutil.rmtree(run_dir / 'policies', ignore_errors=True)


def spawn(args: list[str], locks: list[FileLock], logs: list[Path], cwd: str) -> dict:
    """
    Run ``qrl-nav ARGS`` as a child that dies with this process; copy its output to logs.

    :return: {'returncode', 'tail' (last lines), 'process_s', 'eval_s' (after 'trained')}
    """
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(source_root()),
                                                      env.get('PYTHONPATH')]))
    env['PYTHONSAFEPATH'] = '1'  # python -m must not import from the cwd (3.11+)
    env['PYTHONUNBUFFERED'] = '1'  # the log is complete up to a kill
    command = [sys.executable, '-c', LAUNCHER, str(os.getpid()), '-m', 'qrl_nav.cli', *args]
    handles = [open(log, 'a', buffering=1) for log in logs]  # noqa: SIM115
    started, trained = time.time(), None
    tail = deque(maxlen=TAIL_LINES)
    try:
        for handle in handles:
            handle.write(f'== {time.strftime("%Y-%m-%d %H:%M:%S")} qrl-nav {" ".join(args)}\n')
        child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True, errors='replace', cwd=cwd, env=env,
                                 pass_fds=[lock.fd for lock in locks])
        for lock in locks:
            lock.note(trainer_pid=child.pid)
        for line in child.stdout:
            if trained is None and line.startswith('trained '):
                trained = time.time()
            tail.append(line.rstrip('\n'))
            for handle in handles:
                handle.write(line)
        returncode = child.wait()
    finally:
        for handle in handles:
            handle.close()
    finished = time.time()
    return {'returncode': returncode, 'tail': list(tail), 'process_s': finished - started,
            'eval_s': None if trained is None else finished - trained}


def _training_s(runs: list[dict]) -> float | None:
    """Return the training wall time of runs that started new (their summary's wall_s)."""
    walls = []
    for run in runs:
        try:
            walls.append(json.loads((Path(run['dir']) / 'summary.json').read_text())['wall_s'])
        except (OSError, ValueError, KeyError):
            return None
    return max(walls) if walls else None


def lock_runs(runs: list[dict]) -> dict[str, FileLock]:
    """Take every run's lock (waiting :data:`LOCK_WAIT_S`), or none: LockBusy names one."""
    locks = {}
    try:
        for run in runs:
            Path(run['dir']).mkdir(parents=True, exist_ok=True)
            locks[run['name']] = FileLock(Path(run['dir']) / 'run.lock').acquire(LOCK_WAIT_S)
    except LockBusy:
        for lock in locks.values():
            lock.release()
        raise
    return locks


def run_process(runs: list[dict], args: list[str], locks: dict, out: str) -> tuple[dict, dict]:
    """
    Run one ``qrl-nav`` child for some runs of a task.

    :return: (its timings for sweep.json, run name -> {'ok', 'error', 'action'})
    """
    action = 'resume' if '--resume' in args else 'new'
    if action == 'new':
        for run in runs:
            clear_attempt(Path(run['dir']))
    outcome = spawn(args, [locks[run['name']] for run in runs],
                    [Path(run['dir']) / LOG_NAME for run in runs], out)
    timings = {key: value for key, value in outcome.items() if key != 'tail'}
    timings.update(runs=[run['name'] for run in runs],
                   train_s=_training_s(runs) if action == 'new' else None)
    results = {}
    for run in runs:
        ok = outcome['returncode'] == 0 and run_phase(run['dir']) == 'done'
        error = None if ok else f'exit {outcome["returncode"]}: ' + '\n'.join(outcome['tail'])
        results[run['name']] = {'ok': ok, 'error': error, 'action': action}
    return timings, results


def score_command(run: dict) -> list[str] | None:
    """
    Return ``qrl-nav evaluate --checkpoints`` for a done run whose kept actors are unscored.

    :param run: {'name', 'dir', ...}
    :return: the arguments, or None (already scored, or no kept actors)
    """
    run_dir = Path(run['dir'])
    if (run_dir / SCORES_NAME).is_file() or not any((run_dir / 'policies').glob('policy_*.pt')):
        return None
    try:
        episodes = int(yaml.safe_load((run_dir / 'config.yaml').read_text())['eval_episodes'])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        episodes = DEFAULT_EVAL_EPISODES
    return ['evaluate', '--run', str(run_dir), '--checkpoints', '--episodes', str(episodes),
            '--json']


def score_run(run: dict, locks: dict, out: str) -> tuple[dict | None, str | None]:
    """
    Score a done run's kept actors (see :func:`score_command`).

    :return: (its timings for sweep.json, or None when there was nothing to score; the
        error, or None)
    """
    args = score_command(run)
    if args is None:
        return None, None
    outcome = spawn(args, [locks[run['name']]], [Path(run['dir']) / LOG_NAME], out)
    timings = {key: value for key, value in outcome.items() if key != 'tail'}
    timings.update(runs=[run['name']], train_s=None, scored=True)
    if outcome['returncode'] == 0 and (Path(run['dir']) / SCORES_NAME).is_file():
        return timings, None
    return timings, (f'scoring its checkpoints: exit {outcome["returncode"]}: '
                     + '\n'.join(outcome['tail']))


def run_task(task: dict) -> dict:
    """
    Bring every run of a task to its end (see the module docstring).

    :param task: {'runs': [{'name', 'dir', 'seed'}], 'stacked': bool, 'config': the cell's
        YAML, 'prefix': stacked runs' --out, 'out': the sweep directory, 'code': the
        sweep's :func:`code_version`, 'submitted': time.time() at submission}
    :return: {'runs': name -> {'ok', 'error', 'action'}, 'processes': timings per child,
        'queued_s': submission to start, 'prepare_s': start to the first child,
        'finished': time.time() at the end, 'host', 'pid'}
    """
    started = time.time()
    result = {'runs': {}, 'processes': [], 'queued_s': started - task['submitted'],
              'prepare_s': None, 'host': os.uname().nodename, 'pid': os.getpid()}
    code, refusal = code_version(), None
    if task['code'] and code and code != task['code']:
        refusal = f'{source_root()} is at {code}, the sweep at {task["code"]}: a task must ' \
                  f"run the sweep's code"
    else:
        try:
            locks = lock_runs(task['runs'])
        except LockBusy as error:
            refusal = str(error)
    if refusal is not None:
        result['runs'] = {run['name']: {'ok': False, 'error': refusal, 'action': None}
                          for run in task['runs']}
        result['finished'] = time.time()
        return result
    try:
        phases = {run['name']: run_phase(run['dir']) for run in task['runs']}
        for name in [name for name, phase in phases.items() if phase == 'done']:
            result['runs'][name] = {'ok': True, 'error': None, 'action': 'was done'}
            del phases[name]
        for runs, args in commands(task, phases):
            if result['prepare_s'] is None:
                result['prepare_s'] = time.time() - started
            timings, outcomes = run_process(runs, args, locks, task['out'])
            result['processes'].append(timings)
            result['runs'].update(outcomes)
        for run in task['runs']:
            if not result['runs'].get(run['name'], {}).get('ok'):
                continue
            timings, error = score_run(run, locks, task['out'])
            if timings is not None:
                result['processes'].append(timings)
            if error is not None:
                result['runs'][run['name']].update(ok=False, error=error)
    finally:
        for name, lock in locks.items():
            lock.release(remove=result['runs'].get(name, {}).get('ok', False))
    result['finished'] = time.time()
    return result

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
What a sweep directory says on disk: run phases, locks, sweep.json and the progress line.

Everything here reads files only (no torch, no Ray), so the Ray tasks that import it stay
small and ``qrl-nav sweep --status`` answers at once, from any machine that sees the
directory. A run's phase is read from its files, never remembered:

| phase | files | what a sweep does with it |
|---|---|---|
| ``done`` | ``eval.json`` | nothing |
| ``partial`` | ``checkpoint.pt``, no ``eval.json`` | ``qrl-nav train --resume DIR`` |
| ``new`` | no checkpoint (maybe files of an attempt killed before one) | train anew |

Locks are ``flock`` locks on ``run.lock`` (one per run) and ``sweep.lock`` (one per sweep):
the kernel drops them with the last process holding them, so a killed sweep leaves no
stale lock behind, and a trainer started by a task inherits its run's lock.
"""

from collections.abc import Iterable
import fcntl
import json
import os
from pathlib import Path
import socket
import time

LOCK_NAME = 'run.lock'
SWEEP_LOCK = 'sweep.lock'
STATE_FILE = 'sweep.json'


class LockBusy(Exception):
    """Another live process holds the lock; the message names it."""


class FileLock:
    """An exclusive ``flock`` on a file, with who holds it written inside."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.fd = None

    def acquire(self, wait_s: float = 0.0) -> 'FileLock':
        """
        Take the lock, waiting up to `wait_s` for another holder to let go.

        :raises LockBusy: naming the holder (pid, host, since) after `wait_s`
        """
        deadline = time.monotonic() + wait_s
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                if time.monotonic() >= deadline:
                    raise LockBusy(f'{self.path} is held by {self.holder()}') from None
                time.sleep(0.2)
                continue
            if _same_file(fd, self.path):
                break
            os.close(fd)  # the holder removed the file as we waited: lock the new one
        self.fd = fd
        self.note()
        return self

    def note(self, **extra: object) -> None:
        """Write who holds the lock (and e.g. the trainer's pid) into the lock file."""
        info = {'pid': os.getpid(), 'host': socket.gethostname(),
                'since': time.strftime('%Y-%m-%d %H:%M:%S'), **extra}
        data = (json.dumps(info) + '\n').encode()
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, data, 0)

    def holder(self) -> str:
        try:
            return self.path.read_text().strip() or 'another process'
        except OSError:
            return 'another process'

    def __enter__(self) -> 'FileLock':
        return self if self.fd is not None else self.acquire()

    def __exit__(self, *exc_info: object) -> None:
        self.release()

    def release(self, remove: bool = False) -> None:
        """Let go; `remove` deletes the file first (only once nobody will need it)."""
        if self.fd is None:
            return
        if remove:
            self.path.unlink(missing_ok=True)
        os.close(self.fd)
        self.fd = None


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.fstat(fd).st_ino == os.stat(path).st_ino
    except FileNotFoundError:
        return False


def lock_held(path: str | Path) -> bool:
    """Return whether a live process holds the flock on `path` (False if there is none)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing drops the shared lock if we got it
    return False


def run_phase(run_dir: str | Path) -> str:
    """Return 'done' (eval.json), 'partial' (a checkpoint) or 'new' (see the module table)."""
    run_dir = Path(run_dir)
    if (run_dir / 'eval.json').is_file():
        return 'done'
    if (run_dir / 'checkpoint.pt').is_file():
        return 'partial'
    return 'new'


# --- sweep.json ----------------------------------------------------------------------
def read_state(out: str | Path) -> dict:
    """Read ``<out>/sweep.json``; a ValueError names a directory that is not a sweep's."""
    path = Path(out) / STATE_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f'{out}: no {STATE_FILE} (not a sweep directory)') from None


def write_state(out: str | Path, state: dict) -> None:
    """Write ``<out>/sweep.json`` atomically (a reader never sees half of it)."""
    path = Path(out) / STATE_FILE
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(state, indent=1) + '\n')
    os.replace(tmp, path)


# --- progress ------------------------------------------------------------------------
def _last_row(path: Path) -> dict | None:
    """Return the last row of a CSV file as a dict, reading only its header and tail."""
    try:
        with open(path, 'rb') as handle:
            header = handle.readline().decode().strip().split(',')
            handle.seek(0, os.SEEK_END)
            size = handle.tell()
            handle.seek(max(0, size - 4096))
            lines = handle.read().decode(errors='replace').splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        values = line.split(',')
        if len(values) == len(header) and values[0].isdigit():
            return dict(zip(header, values, strict=True))
    return None


def run_speed(run_dir: str | Path) -> tuple[int, float | None, int]:
    """
    Measure a run from its files.

    :return: (steps done, steps per second of its own wall time or None before its first
        episode, how many seeds shared its process: summary.json's ``stacked_seeds``)
    """
    run_dir = Path(run_dir)
    try:
        summary = json.loads((run_dir / 'summary.json').read_text())
        return (summary['steps'], summary['steps_per_s'] or None,
                len(summary.get('stacked_seeds', [0])))
    except (OSError, ValueError, KeyError):
        pass
    row = _last_row(run_dir / 'episodes.csv')
    if row is None:
        return 0, None, 1
    steps, wall_s = int(row['global_step']), float(row['wall_s'])
    return steps, (steps / wall_s if wall_s > 0 else None), 1


def measure(out: str | Path, runs: dict[str, dict], slots: int) -> dict:
    """
    Count a sweep's runs by state and estimate the time left from the measured speeds.

    Each model's speed is the mean over its measured runs (finished and running) in
    seed-steps per task slot and second (a stacked run of k seeds counts k times its
    steps per second); a model not measured yet takes the mean of all measured runs.
    The time left is the slot-seconds of the steps left, over ``slots`` parallel tasks.

    :param out: the sweep directory
    :param runs: sweep.json's runs: name -> {'model', 'steps', 'group', 'state'}
    :param slots: tasks that run at once (cluster CPUs / CPUs per run)
    :return: {'done', 'running', 'failed', 'left', 'total', 'steps_per_s' (None while no
        running run has logged an episode yet: not measured, rather than 0), 'eta_s'}
    """
    counts = {'done': 0, 'running': 0, 'failed': 0, 'left': 0}
    measured_running = 0
    rates: dict[str, list[float]] = {}
    todo, steps_per_s = [], 0.0
    for name, run in runs.items():
        run_dir = Path(out) / name
        steps, speed, stacked = run_speed(run_dir)
        if run_phase(run_dir) == 'done':
            counts['done'] += 1
        elif lock_held(run_dir / LOCK_NAME):
            counts['running'] += 1
            steps_per_s += speed or 0.0
            measured_running += bool(speed)
            stacked = run.get('group', 1)
            todo.append((run['model'], max(run['steps'] - steps, 0)))
        elif run.get('state') == 'failed':
            counts['failed'] += 1
        else:
            counts['left'] += 1
            todo.append((run['model'], max(run['steps'] - steps, 0)))
        if speed:
            rates.setdefault(run['model'], []).append(speed * stacked)
    measured = [rate for model_rates in rates.values() for rate in model_rates]
    eta_s = None
    if measured and slots > 0:
        fallback = sum(measured) / len(measured)
        slot_s = sum(steps / (sum(rates[model]) / len(rates[model]) if model in rates
                              else fallback) for model, steps in todo)
        eta_s = slot_s / slots
    if counts['running'] and not measured_running:
        steps_per_s = None
    return {**counts, 'total': len(runs), 'steps_per_s': steps_per_s, 'eta_s': eta_s}


def stale_files(run_dir: Path) -> Iterable[Path]:
    """Yield the files that a run killed before its first checkpoint left (all are redone)."""
    names = ('config.yaml', 'episodes.csv', 'policy.pt', 'policy_tail.pt', 'summary.json',
             'checkpoint.pt.tmp')
    yield from (run_dir / name for name in names if (run_dir / name).exists())
    yield from run_dir.glob('events.out.tfevents.*')
    yield from sorted((run_dir / 'policies').glob('policy_*.pt'))

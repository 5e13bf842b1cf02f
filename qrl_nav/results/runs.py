# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Run directories named on a command line, or found under a sweep or results directory."""

import csv
import json
from pathlib import Path
import sys

import numpy as np

from qrl_nav.errors import ConfigError

RUN_MARKER = 'config.yaml'
"""Every run directory holds its TrainConfig as config.yaml (``qrl_nav.learner.config``)."""
SWEEP_STATE = 'sweep.json'
"""A sweep directory's state (``qrl_nav.sweep.state``, which this layer may not import)."""


def find_runs(paths: list[str | Path], require: str) -> tuple[list[Path], list[Path]]:
    """
    Expand paths into run directories: a run itself, or every run found below a directory.

    :param paths: run directories, sweep directories or trees of runs
    :param require: the file each run must hold (e.g. ``eval.json``)
    :return: the runs holding ``require`` (sorted per path) and those found without it,
        each once however many of the paths hold it (a run counted twice would pool its
        seed twice)
    :raises ConfigError: for a path that is no directory or holds no run, and for a run
        named directly that lacks ``require``
    """
    runs, skipped = [], []
    for path in map(Path, paths):
        if (path / RUN_MARKER).is_file():
            if not (path / require).is_file():
                raise ConfigError(f'{path}: no {require} ({_missing_hint(require)})')
            runs.append(path)
            continue
        if not path.is_dir():
            raise ConfigError(f'{path}: no such run directory')
        found = sorted(marker.parent for marker in path.rglob(RUN_MARKER))
        if not found:
            raise ConfigError(f'{path}: neither a run directory ({RUN_MARKER}) nor a '
                              f'directory holding runs')
        for run in found:
            (runs if (run / require).is_file() else skipped).append(run)
    return _once(runs), _once(skipped)


def _once(runs: list[Path]) -> list[Path]:
    """Return the runs in order, each directory once (as first spelt)."""
    first: dict[Path, Path] = {}
    for run in runs:
        first.setdefault(run.resolve(), run)
    return list(first.values())


def _missing_hint(require: str) -> str:
    if require == 'eval.json':
        return 'run `qrl-nav train` to the end'
    return 'not a training run directory'


def short_sweeps(runs: list[Path]) -> list[dict]:
    """
    Return the sweeps whose planned runs are not all among ``runs``.

    A sweep writes each run to a directory of its own below it and plans them in its
    sweep.json's runs, the count ``qrl-nav sweep --status`` shows. A verdict read before
    the planned seeds are in is a look at data still arriving: it can change with the next
    round, and repeated looks are not what the tests' p-values assume.

    :param runs: the finished runs a table or claim reads; those whose parent holds no
        sweep.json belong to no sweep
    :return: ``{'sweep', 'finished', 'planned'}`` for each sweep short of its plan, with
        ``finished`` the planned runs among ``runs``
    """
    read: dict[Path, tuple[Path, set[str]]] = {}  # by the resolved parent: one sweep once
    for run in map(Path, runs):
        read.setdefault(run.resolve().parent, (run.parent, set()))[1].add(run.name)
    short = []
    for directory, names in read.values():
        try:
            planned = set(json.loads((directory / SWEEP_STATE).read_text())['runs'])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # no sweep.json, or not one a sweep wrote: no plan to fall short of
        if not planned <= names:
            short.append({'sweep': str(directory), 'finished': len(planned & names),
                          'planned': len(planned)})
    return short


def warn_short_sweeps(runs: list[Path]) -> list[dict]:
    """Print :func:`short_sweeps_warning` on stderr when a sweep is short; return them."""
    short = short_sweeps(runs)
    if short:
        print('interim: ' + short_sweeps_warning(short), file=sys.stderr)
    return short


def short_sweeps_warning(short: list[dict], quote: str = '') -> str:
    """Return a sentence naming :func:`short_sweeps`' sweeps, each in ``quote`` ('' if none)."""
    if not short:
        return ''
    counts = '; '.join(f"{item['finished']} of the {item['planned']} runs "
                       f"{quote}{item['sweep']}{quote} plans" for item in short)
    return (f'These verdicts read {counts}: a look before the planned seeds are in, they '
            f'can change as seeds land, and none is final until the sweep ends.')


def read_episodes(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Read a run's episodes.csv: global_step, return and success of every episode."""
    path = Path(run_dir) / 'episodes.csv'
    if not path.is_file():
        raise ConfigError(f'{run_dir}: no episodes.csv (not a training run directory)')
    with open(path, newline='') as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(row[key]) for row in rows])
            for key in ('global_step', 'return', 'success')}

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Sweep files: the grid of a sweep as YAML, validated before any work starts.

A sweep file (``config/sweeps/table1.yaml`` is the paper's Table 1)::

    description: the paper's Table 1        # optional
    models: [q_4_3, h_4_3, c_7_7]           # zoo names (qrl_nav.models.zoo)
    mazes: [3x3, 4x4]                       # maze names, or YAML files (relative to this file)
    seeds: [1, 2, 3]
    steps: 120000                           # environment steps of every run
    overrides:                              # optional: TrainConfig keys for every run alike
      checkpoint_every: 5000
      ddpg: {learning_starts: 1000}
    order: mazes                            # optional: mazes (default) or seeds
    stack: 3                                # optional: at most this many seeds per process

Every (model, maze, seed) is one run with the TrainConfig of ``qrl-nav train``'s defaults,
``overrides`` on top, and the grid's model, maze, seed and steps. An unknown key, a value
of the wrong type, an unknown model or maze or an out-of-range value is a ConfigError
naming the file, the key and what is allowed.

``order`` is the order in which runs start. ``mazes``: maze by maze, so a sweep stopped
part-way leaves whole columns of Table 1. ``seeds``: round by round over the seed list,
every (model, maze) getting a round's seeds before any gets the next round's, so a sweep
stopped part-way is balanced over its cells (within one round). A round is one seed, or
with ``stack: N`` the next N seeds, which then train stacked in one process where the
model stacks (bit-identical to single runs, and cheaper); without ``stack`` all new seeds
of a (model, maze) stack into one process.
"""

from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

import yaml

from qrl_nav.errors import ConfigError

SPEC_KEYS = ('description', 'models', 'mazes', 'seeds', 'steps', 'overrides', 'order', 'stack')
ORDERS = ('mazes', 'seeds')
REQUIRED_KEYS = ('models', 'mazes', 'seeds', 'steps')
GRID_KEYS = ('model', 'maze', 'seed', 'steps')
"""TrainConfig keys the grid sets; overrides may not."""


@dataclass(frozen=True)
class Run:
    """One cell of the grid: a run directory ``<out>/<name>``."""

    name: str  # <model>_<maze label>_s<seed>
    model: str
    maze: str  # as TrainConfig takes it: a maze name or an absolute YAML path
    maze_label: str  # the maze's name, for run names and tables
    seed: int


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file."""

    path: str
    description: str
    models: tuple[str, ...]
    mazes: tuple[str, ...]  # TrainConfig values (names, or absolute YAML paths)
    maze_labels: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int
    overrides: dict
    order: str = 'mazes'  # one of ORDERS
    stack: int | None = None  # seeds per stacked process (None: all new seeds of a cell)

    def config_dict(self, model: str, maze: str, seed: int) -> dict:
        """Return the TrainConfig (as a dict) of one cell."""
        from qrl_nav.learner.config import TrainConfig

        values = {**self.overrides, 'model': model, 'maze': maze, 'seed': seed,
                  'steps': self.steps}
        return TrainConfig.from_dict(values).to_dict()

    def runs(self) -> list[Run]:
        """Every cell, models outermost, then mazes, then seeds (the sweep file's order)."""
        return [Run(f'{model}_{label}_s{seed}', model, maze, label, seed)
                for model in self.models
                for maze, label in zip(self.mazes, self.maze_labels)
                for seed in self.seeds]

    def to_dict(self) -> dict:
        return {'path': self.path, 'description': self.description,
                'models': list(self.models), 'mazes': list(self.mazes),
                'seeds': list(self.seeds), 'steps': self.steps, 'overrides': self.overrides,
                'order': self.order, 'stack': self.stack}


def _error(path: Path, key: str, message: str) -> ConfigError:
    return ConfigError(f'{path}: {key}: {message}')


def _names(values: object, path: Path, key: str) -> list[str]:
    if not isinstance(values, list) or not values:
        raise _error(path, key, f'expected a non-empty list, got {values!r}')
    for value in values:
        if not isinstance(value, str):
            raise _error(path, key, f'{value!r} is not a name (a string)')
    if len(set(values)) != len(values):
        raise _error(path, key, f'repeated entries in {values}')
    return values


def _whole_number(value: object, path: Path, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _error(path, key, f'{value!r} is not a whole number')
    if value < minimum:
        raise _error(path, key, f'{value} is below the minimum {minimum}')
    return value


def _check_models(models: list[str], path: Path) -> None:
    from qrl_nav.models.zoo import parse_model_name

    for model in models:
        try:
            parse_model_name(model)
        except ConfigError as error:
            raise _error(path, 'models', str(error)) from None


def _maze_values(mazes: list[str], path: Path) -> tuple[list[str], list[str]]:
    """Return the TrainConfig value and the name of each maze (YAML files made absolute)."""
    from sim_node.mazes import load_maze

    values, labels = [], []
    for maze in mazes:
        value = maze
        if Path(maze).suffix in ('.yaml', '.yml'):
            value = str((path.parent / maze).resolve())
        try:
            labels.append(load_maze(value).name)
        except ConfigError as error:
            raise _error(path, 'mazes', str(error)) from None
        values.append(value)
    if len(set(labels)) != len(labels):
        raise _error(path, 'mazes', f'two mazes share a name: {labels}')
    return values, labels


def _check_types(values: dict, defaults: object, path: Path, where: str) -> None:
    """Check each value against the type of its dataclass default (ints pass as floats)."""
    by_name = {field.name: getattr(defaults, field.name) for field in fields(defaults)}
    for key, value in values.items():
        default = by_name[key]
        if is_dataclass(default):
            if not isinstance(value, dict):
                raise _error(path, f'{where}{key}', f'expected a mapping, got {value!r}')
            continue
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if isinstance(default, bool):
            fits = isinstance(value, bool)
        elif isinstance(default, float):
            fits = number
        elif isinstance(default, int):
            fits = number and isinstance(value, int)
        else:
            fits = isinstance(value, type(default))
        if not fits:
            raise _error(path, f'{where}{key}',
                         f'{value!r} is not a {type(default).__name__} (default {default!r})')


def _check_overrides(overrides: object, path: Path) -> dict:
    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.learner.ddpg import DDPGConfig

    if not isinstance(overrides, dict):
        raise _error(path, 'overrides', f'expected a mapping of TrainConfig keys, got '
                                        f'{overrides!r}')
    allowed = [field.name for field in fields(TrainConfig) if field.name not in GRID_KEYS]
    for key in overrides:
        if key in GRID_KEYS:
            raise _error(path, f'overrides.{key}', 'set by the grid (models, mazes, seeds, '
                                                   'steps), not an override')
        if key not in allowed:
            raise _error(path, 'overrides', f'unknown key {key!r}; allowed: {allowed}')
    _check_types(overrides, TrainConfig(), path, 'overrides.')
    ddpg = overrides.get('ddpg', {})
    ddpg_keys = [field.name for field in fields(DDPGConfig)]
    for key in ddpg:
        if key not in ddpg_keys:
            raise _error(path, 'overrides.ddpg', f'unknown key {key!r}; allowed: {ddpg_keys}')
    _check_types(ddpg, DDPGConfig(), path, 'overrides.ddpg.')
    return overrides


def load_sweep(path: str | Path) -> SweepSpec:
    """
    Read and validate a sweep file.

    :param path: the YAML file
    :return: the sweep, every cell's TrainConfig already built once
    :raises ConfigError: naming the file, the key and the allowed values
    """
    path = Path(path)
    try:
        values = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f'{path}: cannot read sweep file ({error})') from None
    if not isinstance(values, dict):
        raise ConfigError(f'{path}: expected a mapping with keys {list(SPEC_KEYS)}')
    unknown = sorted(set(values) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f'{path}: unknown key(s) {unknown}; allowed: {list(SPEC_KEYS)}')
    missing = [key for key in REQUIRED_KEYS if key not in values]
    if missing:
        raise ConfigError(f'{path}: missing key(s) {missing}; a sweep names {REQUIRED_KEYS}')
    models = _names(values['models'], path, 'models')
    _check_models(models, path)
    mazes, labels = _maze_values(_names(values['mazes'], path, 'mazes'), path)
    seeds = values['seeds']
    if not isinstance(seeds, list) or not seeds:
        raise _error(path, 'seeds', f'expected a non-empty list of whole numbers, got {seeds!r}')
    seeds = [_whole_number(seed, path, 'seeds', 0) for seed in seeds]
    if len(set(seeds)) != len(seeds):
        raise _error(path, 'seeds', f'repeated seeds in {seeds}')
    description = values.get('description', '')
    if not isinstance(description, str):
        raise _error(path, 'description', f'{description!r} is not a string')
    order = values.get('order', 'mazes')
    if order not in ORDERS:
        raise _error(path, 'order', f'{order!r} is not one of {list(ORDERS)}')
    stack = values.get('stack')
    spec = SweepSpec(path=str(path), description=description, models=tuple(models),
                     mazes=tuple(mazes), maze_labels=tuple(labels), seeds=tuple(seeds),
                     steps=_whole_number(values['steps'], path, 'steps', 1),
                     overrides=_check_overrides(values.get('overrides') or {}, path),
                     order=order,
                     stack=None if stack is None else _whole_number(stack, path, 'stack', 1))
    try:  # the TrainConfig checks (ranges, choices) on one cell: they are alike but for names
        spec.config_dict(models[0], mazes[0], seeds[0])
    except ConfigError as error:
        raise _error(path, 'overrides', str(error)) from None
    return spec

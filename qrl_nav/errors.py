# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Errors that the command line reports as one clear line instead of a traceback."""

import dataclasses
import math
import typing

TYPE_NAMES = {bool: 'a bool', int: 'an int', float: 'a number', str: 'a string'}


class QrlNavError(Exception):
    """Base of every error that names a user's bad input (config, file, name)."""


class ConfigError(QrlNavError, ValueError):
    """A configuration key or value is wrong; the message names the key and what is allowed."""


class CheckpointError(QrlNavError):
    """A checkpoint or policy file is corrupt, missing or of another architecture."""


class BagError(QrlNavError):
    """A bag directory or MCAP file is missing, truncated or not a rosbag2 bag."""


class CdrError(QrlNavError, ValueError):
    """Serialized message bytes do not encode their type (a length runs past the end, ...)."""


def check_keys(values: dict, allowed: list[str], where: str) -> None:
    """Raise a ConfigError naming unknown keys of a config mapping and the allowed ones."""
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise ConfigError(f'{where}unknown key(s) {unknown}; allowed: {allowed}')


def _type_name(value) -> str:
    return {**TYPE_NAMES, float: 'a float'}.get(type(value), f'a {type(value).__name__}')


def check_field_types(config, prefix: str = '') -> None:
    """
    Check each bool, int, float or str field of a config dataclass against its annotation.

    An int given for a float widens (``learning_rate: 1`` is 1.0), as YAML writes whole
    numbers without a point; a bool is never a number; a float must be finite.

    :param config: a dataclass instance, checked in place
    :param prefix: put before each key in errors, e.g. ``'ddpg.'``
    :raises ConfigError: naming the key, the value and the type it needs
    """
    hints = typing.get_type_hints(type(config))
    for spec in dataclasses.fields(config):
        expected, value = hints[spec.name], getattr(config, spec.name)
        if expected not in TYPE_NAMES:
            continue
        if expected is float and type(value) is int:
            value = float(value)
            setattr(config, spec.name, value)
        if type(value) is not expected:
            raise ConfigError(f'{prefix}{spec.name}: {value!r:.80} is {_type_name(value)}, '
                              f'expected {TYPE_NAMES[expected]}')
        if expected is float and not math.isfinite(value):
            raise ConfigError(f'{prefix}{spec.name}: {value} is not a finite number')


def check_range(name: str, value: float, low: float | None = None,
                high: float | None = None, low_open: bool = False) -> None:
    """
    Raise a ConfigError naming ``name`` unless ``low <= value <= high``.

    :param low_open: require ``value > low`` instead
    """
    too_low = low is not None and (value <= low if low_open else value < low)
    if too_low or (high is not None and value > high):
        bounds = ('(' if low_open else '[') + f'{"-inf" if low is None else low}, ' + (
            f'{"inf" if high is None else high}' + (']' if high is not None else ')'))
        raise ConfigError(f'{name}: {value} is outside {bounds}')

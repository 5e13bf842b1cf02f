# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Which transport backend this process uses: rclpy or the standalone DDS one, chosen once.

The backend is, in order: the name asked for (``transport.init``'s ``backend``),
``QRL_NAV_TRANSPORT`` (``'rclpy'`` or ``'dds'``), else rclpy if importable, else dds. It
is fixed by the first thing that needs it; asking for another one later is an error.
"""

import importlib
import importlib.util
import os
from types import ModuleType

from qrl_nav.errors import ConfigError

BACKENDS = ('rclpy', 'dds')
BACKEND_ENV = 'QRL_NAV_TRANSPORT'
_BACKEND_MODULES = {'rclpy': 'qrl_nav.transport.ros', 'dds': 'qrl_nav.transport.dds'}
_chosen: dict[str, ModuleType] = {}


def _default_backend_module() -> str:
    requested = os.environ.get(BACKEND_ENV, '').strip()
    if requested:
        if requested not in BACKENDS:
            raise ConfigError(f'{BACKEND_ENV}={requested!r}: expected one of {BACKENDS}')
        return requested
    return 'rclpy' if importlib.util.find_spec('rclpy') is not None else 'dds'


def backend_module(name: str | None = None) -> ModuleType:
    """
    Return the backend module (``ros`` or ``dds``), choosing it on first call.

    :param name: a name from ``BACKENDS`` to require, or None for the default choice.
    :return: the module implementing the node surface.
    """
    if name is not None and name not in BACKENDS:
        raise ConfigError(f'transport backend {name!r}: expected one of {BACKENDS}')
    if not _chosen:
        name = name or _default_backend_module()
        _chosen[name] = importlib.import_module(_BACKEND_MODULES[name])
    elif name is not None and name not in _chosen:
        raise ConfigError(f'transport backend {name!r} requested, but {backend_name()!r} is '
                          'already in use; call transport.init() before using messages')
    return next(iter(_chosen.values()))


def backend_name() -> str:
    """Return ``'rclpy'`` or ``'dds'``: the backend in use (chosen now if not yet)."""
    backend_module()
    return next(iter(_chosen))

# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
ROS 2 command-line arguments without ROS 2: ``--ros-args -p``, ``--params-file``, ``-r``.

The standalone transport reads parameters and remappings as rcl does: values are YAML,
``-p name:=value`` applies to every node (``/**``), ``-p node:name:=value`` and a parameter
file's node section to one node, and the node's own entries win over wildcards. The
values are checked against the declarations by :mod:`~qrl_nav.transport.parameters`.

Stricter than rcl, where it costs a user nothing: a parameter file's value must be one a
ROS 2 parameter can hold, a value of the wrong type names the file it came from, and a
name given to one node (its file section, ``-p node:name:=v``) that the node never
declares is an error naming the file and the node's parameters (rcl ignores such typos).
"""

from typing import Any

import yaml

from qrl_nav.errors import ConfigError

PARAMETER_TYPES = {bool: 'bool', int: 'int', float: 'float', str: 'string'}
"""What a ROS 2 parameter holds: one of these, or a list of one of them."""
ALLOWED_VALUES = 'a bool, int, float, string, or a list of one of those'


class ParamSection(dict):
    """One node's (or ``/**``'s) parameters from one source, which errors name."""

    def __init__(self, values: dict, source: str) -> None:
        super().__init__(values)
        self.source = source


def _flatten(params: dict, prefix: str = '') -> dict:
    """Flatten nested YAML maps to dotted names, as rcl does (``a: {b: 1}`` -> ``a.b``)."""
    flat = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def _check_value(where: str, name: str, value: Any) -> None:
    """Raise a ConfigError unless ``value`` is something a ROS 2 parameter can hold."""
    kinds = {PARAMETER_TYPES.get(type(item)) for item in value} if isinstance(
        value, list) else {PARAMETER_TYPES.get(type(value))}
    if None in kinds or len(kinds) > 1:
        raise ConfigError(f'{where}: parameter {name!r} is {value!r:.80} '
                          f'({type(value).__name__}); a parameter is {ALLOWED_VALUES}')


def load_params_file(path: str) -> list[tuple[str, dict]]:
    """
    Read a ROS 2 parameter file (``<node_name>: ros__parameters: ...``, ``/**`` wildcard).

    :param path: the YAML file.
    :return: ``[(node name without leading '/' or '**', {param: value})]`` in file order;
        each mapping is a :class:`ParamSection` that remembers the file.
    :raises ConfigError: naming the file, and the node and parameter where one is wrong
    """
    where = f'--params-file {path}'
    try:
        with open(path) as stream:
            content = yaml.safe_load(stream) or {}
    except OSError as error:
        raise ConfigError(f'{where}: {error.strerror}') from error
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ConfigError(f'{where}: not valid YAML ({error})') from error
    if not isinstance(content, dict):
        raise ConfigError(f'{where}: expected a map of node names')
    entries = []
    for node_key, body in content.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ConfigError(f'{where}: node {node_key!r} has no ros__parameters key')
        params = body['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{where}: {node_key}.ros__parameters is {params!r:.80}, '
                              'expected a map of parameter names')
        flat = _flatten(params)
        for name, value in flat.items():
            _check_value(f'{where}: {node_key}', name, value)
        entries.append((str(node_key).lstrip('/'), ParamSection(flat, where)))
    return entries


def parse_ros_args(argv: list[str]) -> tuple[list[tuple[str, dict]], dict]:
    """
    Read ``-p [node:]name:=value``, ``--params-file FILE``, ``-r from:=to`` after ``--ros-args``.

    Values are YAML, as in rcl (``-p rate:=10`` is an int, ``-p maze:=maze_3x3`` a string).

    :param argv: the full command line; sections end at ``--`` or the next ``--ros-args``.
    :return: ``(overrides in order, remaps)``; overrides are ``(node or '**', {name: value})``.
    """
    overrides, remaps = [], {}
    in_ros_args = False
    words = iter(argv)
    for word in words:
        if word == '--ros-args':
            in_ros_args = True
        elif word == '--':
            in_ros_args = False
        elif in_ros_args and word in ('-p', '--param', '-r', '--remap', '--params-file'):
            value = next(words, None)
            if value is None:
                raise ConfigError(f'--ros-args {word} needs a value')
            if word == '--params-file':
                overrides.extend(load_params_file(value))
            elif ':=' not in value:
                raise ConfigError(f'--ros-args {word} {value!r}: expected name:=value')
            elif word in ('-p', '--param'):
                name, text = value.split(':=', 1)
                node_key, _, name = name.rpartition(':')  # '-p node:name:=v' is node-specific
                overrides.append((node_key.lstrip('/') or '**',
                                  {name: yaml.safe_load(text) if text else ''}))
            else:
                source, target = value.split(':=', 1)
                remaps[source] = target
    return overrides, remaps


def _is_for(key: str, node_name: str) -> bool:
    """Return whether an override section names this node (not the ``/**`` wildcard)."""
    return key == node_name or key.endswith('/' + node_name)


def find_override(name: str, node_name: str, overrides: list) -> tuple[bool, Any, str]:
    """
    Find a parameter's override as rclpy does: wildcard entries, then the node's own.

    rcl files ``-p name:=value`` under ``/**``, so a node-specific entry in a parameter
    file beats it; among entries of one kind the later source wins.

    :return: ``(found, value, source)``; source names the file, or ``--ros-args -p``.
    """
    found, value, source = False, None, ''
    for specific in (False, True):
        for key, params in overrides:
            if name in params and (_is_for(key, node_name) if specific else key == '**'):
                found, value = True, params[name]
                source = getattr(params, 'source', '--ros-args -p')
    return found, value, source


def override_for(name: str, node_name: str, overrides: list) -> tuple[bool, Any]:
    """Return ``(found, value)`` of :func:`find_override`."""
    return find_override(name, node_name, overrides)[:2]


_CHECKED: set = set()


def check_declared(node_name: str, declared, overrides: list) -> None:
    """
    Refuse parameters given to this node by name that it never declared (a typo).

    rcl ignores them silently; a wildcard (``/**``, plain ``-p``) entry may be meant for
    another node and is not checked.

    :param declared: the names the node declared
    :raises ConfigError: naming the source, the unknown names and the declared ones
    """
    key = (node_name, len(declared), len(overrides))
    if key in _CHECKED:
        return
    for section_key, params in overrides:
        unknown = sorted(set(params) - set(declared)) if _is_for(section_key,
                                                                  node_name) else []
        if unknown:
            raise ConfigError(f'{getattr(params, "source", "--ros-args -p")}: {node_name} '
                              f'has no parameter {", ".join(unknown)}; its parameters: '
                              f'{", ".join(sorted(declared))}')
    _CHECKED.add(key)

# SPDX-License-Identifier: Apache-2.0
"""
ROS 2 command-line arguments without ROS 2: ``--ros-args -p``, ``--params-file``, ``-r``.

The standalone transport reads parameters and remappings as rcl does: values are YAML,
``-p name:=value`` applies to every node (``/**``), ``-p node:name:=value`` and a parameter
file's node section to one node, and the node's own entries win over wildcards. The
values are checked against the declarations by :mod:`~qrl_nav.transport.parameters`.
"""

from typing import Any

import yaml

from qrl_nav.errors import ConfigError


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


def load_params_file(path: str) -> list[tuple[str, dict]]:
    """
    Read a ROS 2 parameter file (``<node_name>: ros__parameters: ...``, ``/**`` wildcard).

    :param path: the YAML file.
    :return: ``[(node name without leading '/' or '**', {param: value})]`` in file order.
    """
    try:
        with open(path) as stream:
            content = yaml.safe_load(stream) or {}
    except OSError as error:
        raise ConfigError(f'--params-file {path}: {error.strerror}') from error
    except yaml.YAMLError as error:
        raise ConfigError(f'--params-file {path}: not valid YAML ({error})') from error
    if not isinstance(content, dict):
        raise ConfigError(f'--params-file {path}: expected a map of node names')
    entries = []
    for node_key, body in content.items():
        if not isinstance(body, dict) or 'ros__parameters' not in body:
            raise ConfigError(
                f'--params-file {path}: node {node_key!r} has no ros__parameters key')
        entries.append((str(node_key).lstrip('/'), _flatten(body['ros__parameters'] or {})))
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


def override_for(name: str, node_name: str, overrides: list) -> tuple[bool, Any]:
    """
    Find a parameter's override as rclpy does: wildcard entries, then the node's own.

    rcl files ``-p name:=value`` under ``/**``, so a node-specific entry in a parameter
    file beats it; among entries of one kind the later source wins.

    :return: ``(found, value)``.
    """
    found, value = False, None
    for specific in (False, True):
        for key, params in overrides:
            is_specific = key == node_name or key.endswith('/' + node_name)
            if name in params and (is_specific if specific else key == '**'):
                found, value = True, params[name]
    return found, value


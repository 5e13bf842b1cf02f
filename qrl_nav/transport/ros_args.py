# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
ROS 2 command-line arguments without ROS 2: ``--ros-args -p``, ``--params-file``, ``-r``.

The standalone transport reads parameters and remappings as rcl does: values are YAML,
``-p name:=value`` applies to every node (``/**``), ``-p node:name:=value`` and a parameter
file's node section to the nodes its key names (``agent_node`` only the one in the root
namespace, ``/**/agent_node`` the one in any), and which value wins follows rcl's order
(:func:`find_override`). The values are checked against the declarations by
:mod:`~qrl_nav.transport.parameters`.

Stricter than rcl, where it costs a user nothing: a parameter file's value must be one a
ROS 2 parameter can hold, a value of the wrong type names the file it came from, and a
name given to one node (its file section, ``-p node:name:=v``) that the node never
declares is an error naming the file and the node's parameters (rcl ignores such typos).
"""

import re
from typing import Any

import yaml

from qrl_nav.errors import ConfigError

WILDCARD = '/**'
"""The key of ``-p name:=value`` and of a file's entry for every node."""
BARE_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
NAME_PART = re.compile(r'[A-Za-z_][A-Za-z0-9_]*|\*\*?')
"""One name of a node key: a name, ``*`` (one name) or ``**`` (any number)."""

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
    Read a ROS 2 parameter file (``<node key>: ros__parameters: ...``).

    A node key is a name, a namespaced name (``/robot1/agent_node``, or ``robot1:`` with
    ``agent_node:`` nested under it) or a pattern (``/**`` every node, ``/**/agent_node``
    agent_node in any namespace, ``*`` one name); each name is letters, digits and ``_``,
    as rcl requires.

    :param path: the YAML file.
    :return: ``[(node key as written, nested ones joined by '/', {param: value})]`` in file
        order; each mapping is a :class:`ParamSection` that remembers the file.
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
    entries: list[tuple[str, dict]] = []
    _read_entries(where, content, '', entries)
    return entries


def _read_entries(where: str, content: dict, namespace: str, entries: list) -> None:
    """Append the node entries of a parameter file's mapping, under a namespace."""
    for name, body in content.items():
        node_key = f'{namespace}/{name}' if namespace else str(name)
        bad = [part for part in node_key.removeprefix('/').split('/')
               if not NAME_PART.fullmatch(part)]
        if bad:
            raise ConfigError(f'{where}: node {node_key!r}: {bad[0]!r} is no name (letters, '
                              "digits and '_', not starting with a digit) nor * or **")
        if not isinstance(body, dict) or not body:
            raise ConfigError(f'{where}: node {node_key!r} has no ros__parameters key')
        if 'ros__parameters' not in body:
            _read_entries(where, body, node_key, entries)  # a namespace over its nodes
            continue
        params = body['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{where}: {node_key}.ros__parameters is {params!r:.80}, '
                              'expected a map of parameter names')
        flat = _flatten(params)
        for parameter, value in flat.items():
            _check_value(f'{where}: {node_key}', parameter, value)
        entries.append((node_key, ParamSection(flat, where)))


def parse_ros_args(argv: list[str]) -> tuple[list[tuple[str, dict]], dict]:
    """
    Read ``-p [node:]name:=value``, ``--params-file FILE``, ``-r from:=to`` after ``--ros-args``.

    Values are YAML, as in rcl (``-p rate:=10`` is an int, ``-p maze:=maze_3x3`` a string).

    :param argv: the full command line; sections end at ``--`` or the next ``--ros-args``.
    :return: ``(overrides in order, remaps)``; overrides are ``(node key or '/**', {name:
        value})``.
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
                if node_key and not BARE_NAME.fullmatch(node_key):
                    raise ConfigError(f'--ros-args {word} {value!r}: {node_key!r} is no bare '
                                      'node name, which is all rcl takes before the ":"')
                overrides.append((node_key or WILDCARD,
                                  {name: yaml.safe_load(text) if text else ''}))
            else:
                source, target = value.split(':=', 1)
                remaps[source] = target
    return overrides, remaps


def _is_for(key: str, node_name: str) -> bool:
    """
    Return whether an override entry names this node (not the ``/**`` wildcard).

    As rcl matches: the key is a fully qualified name, ``agent_node`` is ``/agent_node``
    and so not ``/robot1/agent_node``; ``*`` stands for one name, ``**`` for any number,
    so ``/**/agent_node`` names agent_node in every namespace.

    :param node_name: the node's fully qualified name; a bare name is in the root namespace
    """
    if key == WILDCARD:
        return False
    pattern = re.escape('/' + key.lstrip('/')).replace(r'/\*\*', '(?:/[^/]+)*')
    pattern = pattern.replace(r'\*', '[^/]+')
    return re.fullmatch(pattern, '/' + node_name.lstrip('/')) is not None


def find_override(name: str, node_name: str, overrides: list) -> tuple[bool, Any, str]:
    """
    Find a parameter's override as rcl and rclpy resolve it.

    rcl keeps one entry per key as written (``/**`` for ``-p name:=value``), in the order
    the keys first appear on the command line, files and ``-p`` alike; a later source
    updates its key's entry in place. The node takes every entry that matches its name in
    that order, so the last matching entry wins: ``--params-file f.yaml -p x:=1`` with
    ``agent_node: {x: 2}`` in f.yaml gives 1, but 2 when f.yaml also has a ``/**`` entry
    before it (``-p`` then updates that earlier entry). test_ros2.py checks this against
    rclpy.

    :param node_name: the node's fully qualified name
    :return: ``(found, value, source)``; source names the file, or ``--ros-args -p``.
    """
    entries: dict[str, tuple[bool, Any, str]] = {}
    for key, params in overrides:
        entry = entries.get(key, (False, None, ''))
        if name in params:
            entry = (True, params[name], getattr(params, 'source', '--ros-args -p'))
        entries[key] = entry  # a key keeps the place it first appeared at
    found = (False, None, '')
    for key, entry in entries.items():
        if entry[0] and (key == WILDCARD or _is_for(key, node_name)):
            found = entry
    return found


_CHECKED: set = set()


def check_declared(node_name: str, declared, overrides: list) -> list[str]:
    """
    Refuse parameters given to this node by name that it never declared (a typo).

    rcl ignores them silently. An entry that names nodes by a pattern (``/**``, plain
    ``-p``, ``/robot1/*``) may be meant for another node and is not checked; one keyed by
    agent_node's bare name while this agent_node runs under a namespace is not for it
    (rcl names only ``/agent_node`` so), which rcl does not say either: that gives a warning.

    :param node_name: the node's fully qualified name
    :param declared: the names the node declared
    :return: the warnings, the first time these overrides are checked for this node
    :raises ConfigError: naming the source, the unknown names and the declared ones
    """
    key = (node_name, frozenset(declared),
           tuple((section_key, tuple(params)) for section_key, params in overrides))
    if key in _CHECKED:
        return []
    namespace, _, name = ('/' + node_name.lstrip('/')).rpartition('/')
    warnings = []
    for section_key, params in overrides:
        source = getattr(params, 'source', '--ros-args -p')
        if '*' in section_key.rpartition('/')[2]:
            continue
        if _is_for(section_key, node_name):
            unknown = sorted(set(params) - set(declared))
            if unknown:
                raise ConfigError(f'{source}: {node_name} has no parameter '
                                  f'{", ".join(unknown)}; its parameters: '
                                  f'{", ".join(sorted(declared))}')
        elif namespace and section_key.lstrip('/') == name:
            warnings.append(f'{source}: its entry {section_key!r} names /{name}, not this '
                            f'node {node_name}, so its values do not apply here; '
                            f"'/**/{name}' names {name} in any namespace")
    _CHECKED.add(key)
    return warnings

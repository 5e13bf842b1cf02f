# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The reference pages of docs/reference/, generated from the code so that they cannot drift.

- ``cli.md``: every ``qrl-nav`` subcommand's options, from the real argparse parser;
- ``parameters.md``: every node parameter with type, default, range and description,
  from the nodes' ``PARAMETERS`` tables;
- ``config.md``: every key of a run's configuration (TrainConfig, DDPGConfig) with its
  default and the comment beside it in the source;
- ``topics.md``: every publisher and subscription of the three nodes, with type and QoS,
  read from their source.

Usage: ``python scripts/reference_docs.py`` writes them; ``--check`` exits 1 naming the
pages that differ (``test/test_docs_site.py`` runs it).
"""

import argparse
import ast
from dataclasses import fields
import inspect
import os
from pathlib import Path
import re
import sys

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / 'docs' / 'reference'


def cli_page() -> str:
    from qrl_nav.cli import build_parser

    os.environ['COLUMNS'] = '100'  # argparse wraps help to the terminal: the same everywhere
    parser = build_parser()
    lines = ['# qrl-nav commands', '', 'Generated from the argparse parser '
             '(`scripts/reference_docs.py`).', '']
    subparsers = next(action for action in parser._actions
                      if isinstance(action, argparse._SubParsersAction))
    for name, sub in sorted(subparsers.choices.items()):
        lines += [f'## qrl-nav {name}', '', '```text', sub.format_help().rstrip(), '```', '']
    return '\n'.join(lines)


def _value(value) -> str:
    return f'`{value!r}`'


def parameters_page() -> str:
    from qrl_nav.nodes import agent_node, trainer_node
    from sim_node import node as sim_node

    lines = ['# Node parameters', '', "Generated from the nodes' `PARAMETERS` tables "
             '(`scripts/reference_docs.py`); `ros2 param describe` gives the same.', '']
    for name, module in (('sim_node', sim_node), ('agent_node', agent_node),
                         ('trainer_node', trainer_node)):
        lines += [f'## {name}', '', '| parameter | type | default | range | live | what |',
                  '|---|---|---|---|---|---|']
        for key, param in module.PARAMETERS.items():
            bounds = '' if param.low is None and param.high is None else \
                f'{param.low} .. {param.high}'
            if param.choices:
                bounds = ', '.join(param.choices)
            description = param.description.replace('|', '/').replace('\n', ' ')
            lines.append(f'| `{key}` | {type(param.default).__name__} | {_value(param.default)} '
                         f'| {bounds} | {"yes" if param.live else ""} | {description} |')
        lines.append('')
    return '\n'.join(lines)


def _comments(cls) -> dict[str, str]:
    """Return the comment beside (or above) each field in the dataclass's source."""
    comments, pending = {}, []
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if stripped.startswith('#'):
            pending.append(stripped.lstrip('# '))
            continue
        match = re.match(r'(\w+): [^=]+=.*?(?:#\s*(.*))?$', stripped)
        if match:
            comments[match.group(1)] = ' '.join(pending + [match.group(2) or '']).strip()
        pending = []
    return comments


def config_page() -> str:
    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.learner.ddpg import DDPGConfig

    lines = ['# Run configuration', '', "Every key of a run's `config.yaml` (`qrl-nav train "
             "--config`, a sweep's `overrides`), generated from the dataclasses "
             '(`scripts/reference_docs.py`).', '']
    for title, cls, prefix in (('TrainConfig', TrainConfig, ''),
                               ('DDPGConfig (under `ddpg:`)', DDPGConfig, 'ddpg.')):
        comments, defaults = _comments(cls), cls()
        lines += [f'## {title}', '', '| key | default | what |', '|---|---|---|']
        for field in fields(cls):
            if field.name == 'ddpg':
                continue
            text = comments.get(field.name, '').replace('|', '/')
            lines.append(f'| `{prefix}{field.name}` | {_value(getattr(defaults, field.name))} '
                         f'| {text} |')
        lines.append('')
    return '\n'.join(lines)


QOS_MEANING = {'SENSOR_QOS': 'sensor data: best effort, keep last 5',
               'sensor_qos': 'sensor data: best effort, keep last 5',
               'RELIABLE_QOS': 'reliable, keep last 10', 'reliable_qos': 'reliable, keep last 10',
               'latched_qos': 'reliable, transient local (latched)'}


def _qos(node: ast.AST) -> str:
    """Name a QoS expression of the source, and what its names mean."""
    text = ast.unparse(node)
    names = [name for name in QOS_MEANING if re.search(rf'\b{name}\b', text)]
    meaning = '; '.join(dict.fromkeys(QOS_MEANING[name] for name in names))
    return f'`{text}`' + (f' ({meaning})' if meaning else '')


def endpoints(path: Path) -> list[tuple[str, str, str, str]]:
    """Return (publishes|subscribes, message type, topic, QoS) of a node's source."""
    from qrl_nav.transport.msgs import TYPE_NAMES

    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in ('create_publisher', 'create_subscription')):
            continue
        kind = 'publishes' if node.func.attr == 'create_publisher' else 'subscribes'
        message = ast.unparse(node.args[0]).removeprefix('msgs.')
        message = TYPE_NAMES.get(message, message)
        topic = node.args[1]
        topic = topic.value if isinstance(topic, ast.Constant) else ast.unparse(topic)
        qos = node.args[2] if kind == 'publishes' else node.args[3]
        found.append((kind, message, topic, _qos(qos)))
    return found


def topics_page() -> str:
    lines = ['# Topics', '', 'Every publisher and subscription of the three nodes, read from '
             "their source (`scripts/reference_docs.py`); relative names take the node's "
             'namespace and remappings. Conditions and meanings: the node pages and '
             '[ROS 2](../ros2.md).', '']
    for name, path in (('sim_node', 'sim_node/node.py'),
                       ('agent_node', 'qrl_nav/nodes/agent_node.py'),
                       ('trainer_node', 'qrl_nav/nodes/trainer_node.py')):
        lines += [f'## {name}', '', '| | type | topic | QoS |', '|---|---|---|---|']
        lines += [f'| {kind} | `{message}` | `{topic}` | {qos} |'
                  for kind, message, topic, qos in endpoints(REPO / path)]
        lines.append('')
    return '\n'.join(lines)


PAGES = {'cli.md': cli_page, 'parameters.md': parameters_page, 'config.md': config_page,
         'topics.md': topics_page}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('--check', action='store_true')
    args = parser.parse_args()
    stale = []
    for name, make in PAGES.items():
        text = make()
        path = OUT / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path.relative_to(REPO)))
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    if stale:
        print(f'out of date: {", ".join(stale)}; run python scripts/reference_docs.py',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

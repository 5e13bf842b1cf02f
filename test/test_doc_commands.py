# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Every command in a code block of the README and docs/ means what it says.

``qrl-nav`` lines parse against the real argparse; ``ros2 launch qrl_nav <file>`` takes
only arguments the launch file declares; ``ros2 run qrl_nav <node> --ros-args -p
name:=value`` names a parameter the node declares, with a value of its type.
"""

import ast
from pathlib import Path
import re
import shlex

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
PLACEHOLDER = re.compile(r'<[^>]*>|\.\.\.')


def commands(page: Path) -> list[tuple[int, list[str]]]:
    """Return (line number, words) of every command line in the page's code blocks."""
    found, fence = [], None
    for number, line in enumerate(page.read_text().splitlines(), 1):
        if line.startswith('```'):
            fence = None if fence is not None else line[3:].strip()
            continue
        if fence not in ('bash', 'sh', 'console') or not line.strip():
            continue
        text = line.split('  #', 1)[0].strip()
        if PLACEHOLDER.search(text):
            continue  # a template the reader fills in
        for part in re.split(r'\s*(?:&&|;|\|)\s*', text):
            try:
                words = shlex.split(part)
            except ValueError:
                continue
            if words:
                found.append((number, words))
    return found


def launch_arguments(name: str) -> set[str]:
    """Return the ARGUMENTS keys of a launch file, read without importing launch."""
    tree = ast.parse((REPO / 'launch' / name).read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'ARGUMENTS':
            return {key.value for key in node.value.keys}
    raise AssertionError(f'{name} has no ARGUMENTS')


def node_parameters(executable: str) -> dict:
    from qrl_nav.nodes import agent_node, trainer_node
    from sim_node import node as sim_node
    module = {'sim_node': sim_node, 'agent_node': agent_node,
              'trainer_node': trainer_node}[executable]
    return module.PARAMETERS


def check_parameter(executable: str, assignment: str) -> None:
    name, _, text = assignment.partition(':=')
    parameters = node_parameters(executable)
    if name == 'use_sim_time':
        return
    assert name in parameters, f'{executable} has no parameter {name}'
    default, value = parameters[name].default, yaml.safe_load(text)
    if isinstance(default, bool):
        assert isinstance(value, bool), f'{name}:={text} is not a bool'
    elif isinstance(default, float):
        assert isinstance(value, int | float) and not isinstance(value, bool), \
            f'{name}:={text} is not a number'
    elif isinstance(default, int):
        assert isinstance(value, int) and not isinstance(value, bool), \
            f'{name}:={text} is not an integer'
    elif isinstance(default, list):
        assert isinstance(value, list), f'{name}:={text} is not a list'


def check(words: list[str]) -> None:
    from qrl_nav.cli import build_parser
    if words[0] == 'qrl-nav':
        try:
            build_parser().parse_args(words[1:])
        except SystemExit as error:
            raise AssertionError(f'qrl-nav does not parse {words[1:]}') from error
    elif words[:3] == ['ros2', 'launch', 'qrl_nav']:
        declared = launch_arguments(words[3])
        for word in words[4:]:
            if ':=' in word:
                assert word.split(':=')[0] in declared, f'{words[3]} declares no {word}'
    elif words[:3] == ['ros2', 'run', 'qrl_nav'] and '--ros-args' in words:
        rest = words[words.index('--ros-args') + 1:]
        for flag, value in zip(rest, rest[1:]):
            if flag == '-p':
                check_parameter(words[3], value)


@pytest.mark.parametrize('page', PAGES, ids=[page.name for page in PAGES])
def test_every_command_in_the_docs_is_real(page):
    problems = []
    for number, words in commands(page):
        try:
            check(words)
        except AssertionError as error:
            problems.append(f'{page.name}:{number}: {error}')
    assert not problems, '\n'.join(problems)


def test_the_checker_can_fail():
    with pytest.raises(AssertionError, match='no parameter max_range_m'):
        check(['ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args', '-p', 'max_range_m:=5'])
    with pytest.raises(AssertionError, match='not a number'):
        check(['ros2', 'run', 'qrl_nav', 'agent_node', '--ros-args', '-p', 'rate_hz:=fast'])
    with pytest.raises(AssertionError, match='declares no cmd_type'):
        check(['ros2', 'launch', 'qrl_nav', 'deploy.launch.py', 'cmd_type:=twist'])
    with pytest.raises(AssertionError, match='does not parse'):
        check(['qrl-nav', 'train', '--no-such-flag'])

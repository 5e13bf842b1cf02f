# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The `qrl-nav` command: each module that owns a command registers its subparser here."""

import argparse
import importlib
import sys

from qrl_nav.errors import QrlNavError

# Each module defines `add_commands(subparsers)`; every parser sets `func(args) -> int`.
COMMAND_MODULES = (
    'sim_node.calibrate',
    'qrl_nav.models.zoo',
    'qrl_nav.learner.cli',
    'qrl_nav.learner.hardware',
    'qrl_nav.results.table',
    'qrl_nav.results.claims',
    'qrl_nav.results.figures',
    'qrl_nav.sweep.driver',
    'qrl_nav.bench.cli',
    'qrl_nav.bag.cli',
    'qrl_nav.nodes.deploy',
    'qrl_nav.demo',
)


def build_parser() -> argparse.ArgumentParser:
    """Build the `qrl-nav` parser with the commands of every module in COMMAND_MODULES."""
    parser = argparse.ArgumentParser(
        prog='qrl-nav', description='Quantum, hybrid and classical DDPG maze navigation.')
    subparsers = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).add_commands(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one `qrl-nav` command and return its exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except QrlNavError as error:
        print(f'qrl-nav: error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('qrl-nav: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())

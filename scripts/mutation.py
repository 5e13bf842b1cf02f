# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Mutation testing of the pure maths and the learner with mutmut, one module at a time.

``make mutation`` runs it (not part of ``make test``: it takes tens of minutes). For each
module of :data:`MODULES` a scratch folder ``build/mutation/<module>/`` gets links to the
package and the tests and a ``pyproject.toml`` whose ``[tool.mutmut]`` mutates that one
file and runs only its fast test files; mutmut then runs, per mutant, the tests of that
selection that reach the mutated function. The killed and surviving counts per module
go to ``build/mutation/summary.json``, the survivors' names to each module's
``survivors.txt`` (``mutmut show NAME`` in its folder prints the diff). Surviving
mutants are explained in docs/mutation.md.

Usage: ``python scripts/mutation.py [MODULE ...] [--max-children N]``, modules by their
short name (``features``, ``ddpg``, ...); default all, one child process.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tomllib

REPO = Path(__file__).resolve().parent.parent
BUILD = REPO / 'build' / 'mutation'
MODULES = {
    'features': ('qrl_nav/mdp/features.py', ['test/test_features.py']),
    'reward': ('qrl_nav/mdp/reward.py', ['test/test_reward.py']),
    'kinematics': ('qrl_nav/mdp/kinematics.py', ['test/test_kinematics.py']),
    'replay': ('qrl_nav/learner/replay.py', ['test/test_replay.py']),
    'ddpg': ('qrl_nav/learner/ddpg.py', ['test/test_ddpg.py', 'test/test_actor_loss_clip.py']),
    'circuit': ('qrl_nav/models/circuit.py', ['test/test_vqc.py']),
}
"""Short name: (module mutated, the fast test files run against its mutants)."""
LINKED = ('qrl_nav', 'sim_node', 'test', 'config', 'bags', 'launch', 'resource',
          'package.xml', 'setup.py', 'setup.cfg')
"""What a scratch folder links to in the repository (mutmut copies it into mutants/)."""


def mutmut_config(module: str, tests: list[str]) -> str:
    """Return the repository's pyproject.toml with a ``[tool.mutmut]`` for one module."""
    base = (REPO / 'pyproject.toml').read_text()
    if '[tool.mutmut]' in base:
        raise SystemExit('pyproject.toml has its own [tool.mutmut]: remove it')
    section = {
        'source_paths': ['qrl_nav', 'sim_node'],
        'only_mutate': [module],
        'pytest_add_cli_args_test_selection': tests,
        'pytest_add_cli_args': ['-p', 'no:cacheprovider', '-p', 'no:randomly'],
        'also_copy': [name for name in LINKED if name not in ('qrl_nav', 'sim_node')],
        'use_git_change_detection': False,
    }
    lines = ['', '[tool.mutmut]'] + [f'{key} = {json.dumps(value)}'
                                     for key, value in section.items()]
    return base + '\n'.join(lines) + '\n'


def prepare(name: str) -> Path:
    """Make ``build/mutation/<name>/`` afresh: links, config, no old mutants."""
    module, tests = MODULES[name]
    folder = BUILD / name
    if folder.exists():
        subprocess.run(['rm', '-rf', str(folder)], check=True)
    folder.mkdir(parents=True)
    for item in LINKED:
        if (REPO / item).exists():
            (folder / item).symlink_to(REPO / item)
    config = mutmut_config(module, tests)
    tomllib.loads(config)  # a broken config fails here, not inside mutmut
    (folder / 'pyproject.toml').write_text(config)
    return folder


def run_module(name: str, max_children: int) -> dict:
    """Run mutmut on one module; return its counts and write its survivors' names."""
    folder = prepare(name)
    mutmut = str(Path(sys.executable).parent / 'mutmut')
    # mutmut forks a worker per mutant from a process that has run torch: OpenMP's thread
    # pool does not survive a fork (a circuit mutant hung in futex_wait), one thread does
    env = {**os.environ, 'PYTHONDONTWRITEBYTECODE': '1', 'OMP_NUM_THREADS': '1',
           'MKL_NUM_THREADS': '1'}
    with open(folder / 'mutmut.log', 'w') as log:  # its progress line redraws thousands of times
        subprocess.run([mutmut, 'run', '--max-children', str(max_children)], cwd=folder,
                       env=env, check=True, stdout=log, stderr=subprocess.STDOUT)
    subprocess.run([mutmut, 'export-cicd-stats'], cwd=folder, env=env, check=True,
                   stdout=subprocess.DEVNULL)
    stats = json.loads((folder / 'mutants' / 'mutmut-cicd-stats.json').read_text())
    listing = subprocess.run([mutmut, 'results'], cwd=folder, env=env, check=True,
                             capture_output=True, text=True).stdout
    (folder / 'survivors.txt').write_text(listing)
    return {'module': MODULES[name][0], 'tests': MODULES[name][1], **stats}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('modules', nargs='*', metavar='MODULE',
                        help=f'default: all of {", ".join(MODULES)}')
    parser.add_argument('--max-children', type=int, default=1)
    args = parser.parse_args(argv)
    if not (Path(sys.executable).parent / 'mutmut').is_file():
        parser.error(f"no mutmut beside {sys.executable}: pip install -e '.[mutation]' "
                     '(or run make mutation)')
    unknown = sorted(set(args.modules) - MODULES.keys())
    if unknown:
        parser.error(f'unknown module(s) {unknown}: choose from {list(MODULES)}')
    summary_path = BUILD / 'summary.json'
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    for name in args.modules or list(MODULES):
        summary[name] = run_module(name, args.max_children)
        summary_path.write_text(json.dumps(summary, indent=2) + '\n')
        counts = summary[name]
        print(f"{name}: {counts['killed']} killed of {counts['total']}, "
              f"{counts['survived']} survived", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

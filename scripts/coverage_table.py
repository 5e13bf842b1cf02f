# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Per-package line and branch coverage, as a Markdown table, from coverage.py's JSON report.

``make test-all`` writes ``build/coverage.json``; ``python scripts/coverage_table.py
[build/coverage.json]`` prints the table CONTRIBUTING.md shows. A package is a
folder (``qrl_nav/models``); a package's own top-level modules count under its name.
"""

from collections import defaultdict
import json
from pathlib import Path
import sys

REPO = Path(__file__).resolve().parent.parent


def package_of(path: str) -> str:
    """Return the package (folder, as a dotted name) a measured file belongs to."""
    return '.'.join(Path(path).parent.parts)


def totals_by_package(report: dict) -> dict[str, dict[str, int]]:
    """Sum coverage.py's per-file counts over each package."""
    keys = ('num_statements', 'missing_lines', 'num_branches', 'covered_branches')
    sums: dict[str, dict[str, int]] = defaultdict(lambda: dict.fromkeys(keys, 0))
    for path, data in report['files'].items():
        for key in keys:
            sums[package_of(path)][key] += data['summary'][key]
    return dict(sorted(sums.items()))


def percent(part: int, whole: int) -> str:
    return f'{100.0 * part / whole:.0f} %' if whole else '-'


def table(report: dict) -> str:
    """Return the Markdown table: package, statements, line coverage, branches, branch coverage."""
    rows = ['| package | statements | lines covered | branches | branches covered |',
            '| --- | ---: | ---: | ---: | ---: |']
    everything = dict.fromkeys(('num_statements', 'missing_lines', 'num_branches',
                                'covered_branches'), 0)
    for package, sums in totals_by_package(report).items():
        for key, value in sums.items():
            everything[key] += value
        rows.append(_row(f'`{package}`', sums))
    rows.append(_row('all', everything))
    return '\n'.join(rows)


def _row(name: str, sums: dict[str, int]) -> str:
    statements, missing = sums['num_statements'], sums['missing_lines']
    branches, covered = sums['num_branches'], sums['covered_branches']
    return (f'| {name} | {statements} | {percent(statements - missing, statements)} | '
            f'{branches} | {percent(covered, branches)} |')


def main(argv: list[str]) -> int:
    path = Path(argv[0]) if argv else REPO / 'build' / 'coverage.json'
    print(table(json.loads(path.read_text())))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))

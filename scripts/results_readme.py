# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The results blocks of the README and docs/results.md, generated from the committed runs.

The paper's claims with their verdicts (``qrl-nav claims``), Table 1 with intervals over
seeds and its verdicts against the paper (``qrl-nav table --paper``), each over the Table 1
sweep and the claims sweep together, then how steady each cell's checkpoint actors were
and what the seeds cost. ``test/test_results_readme.py`` regenerates it and fails when
the committed block differs.

Usage: ``python scripts/results_readme.py docs/results/table1 docs/results/claims``
(prints Markdown; ``--headline``: the README's short block, the claims' verdicts and
Table 1's verdict count); ``--write FILE ...`` replaces the blocks between ``<!-- results
-->`` and ``<!-- /results -->``, and ``<!-- headline -->`` and ``<!-- /headline -->``, in
each FILE instead; ``--check FILE ...`` exits 1 naming each FILE whose blocks differ.
``--committed`` reads only the runs whose ``eval.json`` git tracks (committed or staged):
a sweep writing into its directory leaves finished runs there before they are landed.
"""

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys

from qrl_nav.errors import ConfigError
from qrl_nav.results.claims import evaluate_claims, load_claims, seed_scores, sentence
from qrl_nav.results.runs import find_runs, short_sweeps, short_sweeps_warning
from qrl_nav.results.table import (
    LATE_STEP,
    beside_paper,
    markdown,
    paper_table,
    split_scored,
    steadiness_markdown,
    steadiness_rows,
    table_rows,
    with_intervals,
)
from qrl_nav.sweep.state import read_state

FAMILIES = {'q': 'quantum (q_*)', 'h': 'hybrid (h_*)', 'c': 'classical (c_*)'}
MARKERS = ('<!-- results -->', '<!-- /results -->')
HEADLINE = ('<!-- headline -->', '<!-- /headline -->')
"""The README's short block: the claims' verdicts and Table 1's verdict count."""


def table_heading(rows: list[dict]) -> str:
    """Return the Table 1 block's heading: the pooled correlation and what it makes of a run."""
    rho, deff = rows[0]['icc'], rows[0]['design_effect']  # one for the whole table
    episodes = sum(row['episodes'] for row in rows) / sum(len(row['seeds']) for row in rows)
    return (f'\n**Table 1** (success rate with its 95 % interval over seeds; the pooled '
            f"intra-run correlation of test outcomes is {rho:.2f}, so a run's "
            f'{episodes:g} test episodes count as {episodes / deff:.1f} independent trials, '
            f'design effect {deff:.2f}; a verdict against the paper only where the interval '
            f'of the difference excludes 0):\n')


def family_costs(run_dirs: list[Path], stack: int = 1) -> list[str]:
    """
    Per family: runs and CPU-hours per run.

    A run costs its ``cpu_share_s``, its share of its processes' CPU time. Runs from before
    that key: a stacked task's ``cpu_s`` is its process's, shared by its seeds (counted once
    per task); a seed resumed alone after a stop cut its stack counts the stack's time
    before the cut in full, and in a sweep that stacks (``stack`` > 1) the lines end by
    saying how many runs that is.
    """
    tasks: dict[str, dict[tuple, tuple[float, int]]] = {}  # family -> task -> (CPU s, runs)
    resumed_alone = 0
    for run in run_dirs:
        summary = json.loads((run / 'summary.json').read_text())
        cell = (summary['model'], summary['maze'])
        if 'cpu_share_s' in summary:  # the run's own share: one task of one run
            key, cost = (*cell, summary['seed']), (summary['cpu_share_s'], 1)
        else:  # a stack's process time, once for all its seeds
            seeds = tuple(summary.get('stacked_seeds') or [summary['seed']])
            key, cost = (*cell, seeds), (summary['cpu_s'], len(seeds))
            resumed_alone += stack > 1 and 'stacked_seeds' not in summary
        tasks.setdefault(summary['model'][0], {})[key] = cost
    lines = ['| family | runs | CPU s per run | CPU-hours |', '|---|---:|---:|---:|']
    for letter, name in FAMILIES.items():
        found = tasks.get(letter, {}).values()
        if found:
            cpu, runs = sum(cost for cost, _ in found), sum(count for _, count in found)
            lines.append(f'| {name} | {runs} | {cpu / runs:,.0f} | {cpu / 3600:.1f} |')
    if resumed_alone:
        lines.append(f'\n{resumed_alone} of these runs were resumed seed by seed after a stop '
                     f"cut their stack of {stack}: each counts the whole stack's CPU time "
                     f'before the cut, so their figures are too high.')
    return lines


def sweep_stack(sweep: str | Path) -> int:
    """Return the seeds a sweep stacks in one process (its sweep.json's spec; 1 without)."""
    try:
        return int(read_state(sweep)['spec'].get('stack', 1))
    except (OSError, ValueError, KeyError):
        return 1


def interim(run_dirs: list[Path]) -> str:
    """Return the blocks' warning for the sweeps short of their plan ('' if none)."""
    warning = short_sweeps_warning(short_sweeps(run_dirs), quote='`')
    return f'**Interim**: {warning}' if warning else ''


def finished(sweep: Path, committed: bool = False) -> list[Path]:
    """
    Return a sweep directory's finished runs (none yet: an empty list).

    :param committed: only those whose ``eval.json`` is in git's index
    """
    try:
        runs = find_runs([str(sweep)], require='eval.json')[0]
    except ConfigError:
        return []
    if not committed:
        return runs
    listed = subprocess.run(['git', 'ls-files', '-z', '--', '.'], cwd=sweep,
                            capture_output=True, text=True, check=True).stdout
    tracked = {(sweep / name).resolve() for name in listed.split('\0') if name}
    return [run for run in runs if (Path(run) / 'eval.json').resolve() in tracked]


def results(sweeps: list[Path], committed: bool = False) -> dict:
    """
    Read and evaluate the sweeps' finished runs once, for both blocks.

    :return: {'by_sweep': sweep -> its finished runs, 'run_dirs': all of them, 'interim':
        :func:`interim`'s warning, 'claims': the claims' verdicts on the final actors,
        'rows': Table 1 beside the paper}
    """
    by_sweep = {sweep: finished(sweep, committed) for sweep in sweeps}
    run_dirs = [run for runs in by_sweep.values() for run in runs]
    return {'by_sweep': by_sweep, 'run_dirs': run_dirs, 'interim': interim(run_dirs),
            'claims': evaluate_claims(seed_scores(run_dirs), load_claims(), improvement=False),
            'rows': beside_paper(with_intervals(table_rows(run_dirs)), paper_table())}


def block(found: dict) -> str:
    """Return the Markdown block (see the module docstring) of :func:`results`."""
    by_sweep, run_dirs, rows = found['by_sweep'], found['run_dirs'], found['rows']
    parts = ['Finished runs: ' + ', '.join(f'{len(runs)} in `{sweep}`'
                                           for sweep, runs in by_sweep.items()) + '.\n']
    if found['interim']:
        parts.append(found['interim'] + '\n')
    parts.append("**The paper's claims** (the final actor, as the paper tests it; each seed's "
                 'score is its mean over the three mazes):\n')
    parts += [f'- {sentence(claim)}' for claim in found['claims']]
    tails = seed_scores(run_dirs, actor='tail')
    if any(len(seeds) >= 2 for seeds in tails.values()):
        parts.append('\nThe same claims on the tail-averaged actors (the runs that have one):\n')
        parts += [f'- {sentence(claim)}'
                  for claim in evaluate_claims(tails, load_claims(), improvement=False)]
    parts.append(table_heading(rows))
    parts.append(markdown(rows))
    scored, unscored = split_scored(run_dirs)
    parts.append(f'\n**Steadiness**: the checkpoint actors from {LATE_STEP:,} steps on (every '
                 f'10,000 steps, tested as the final actor), pooled over seeds.\n')
    parts.append(steadiness_markdown(steadiness_rows(scored)))
    if unscored:
        parts.append(f'\nWithout checkpoint scores: {len(unscored)} runs.')
    parts.append("\n**What the seeds cost** (CPU time from the runs' summaries):\n")
    for sweep, runs in by_sweep.items():
        if runs:
            parts.append(f'`{sweep}`:\n')
            parts.append('\n'.join(family_costs(runs, sweep_stack(sweep))) + '\n')
    return '\n'.join(parts).rstrip() + '\n'


def headline(found: dict) -> str:
    """Return the README's short block of :func:`results`: claims' and Table 1's verdicts."""
    claims, rows = found['claims'], found['rows']
    counts = {verdict: sum(row.get('verdict') == verdict for row in rows)
              for verdict in ('above', 'below', 'consistent')}
    lines = [f'- {found["interim"]}'] if found['interim'] else []
    for claim in claims:
        seeds = sorted({n for pair in claim['pairs'] for n in pair['seeds']})
        n = f'{seeds[0]}' if len(seeds) == 1 else f'{seeds[0]}-{seeds[-1]}'
        lines.append(f'- {claim["id"]}. {claim["text"]}: **{claim["verdict"]}** '
                     f'(n = {n} seeds a model)')
    lines.append(f'- Table 1, {len(rows)} cells (success rate, 95 % interval over seeds): '
                 f'{counts["above"]} above the paper, {counts["below"]} below, '
                 f'{counts["consistent"]} consistent with it.')
    return '\n'.join(lines) + '\n'


def replace_block(text: str, new: str, markers: tuple[str, str] = MARKERS) -> str:
    """Return text with the block between ``markers`` replaced by ``new``."""
    start, end = (re.escape(marker) for marker in markers)
    if not re.search(f'{start}.*?{end}', text, flags=re.S):
        raise SystemExit(f'no {markers[0]} ... {markers[1]} block to replace')
    return re.sub(f'{start}.*?{end}', lambda _: f'{markers[0]}\n{new}{markers[1]}', text,
                  flags=re.S)


def rewritten(text: str, found: dict) -> str:
    """Return a page's text with its results and headline blocks (those it has) regenerated."""
    if MARKERS[0] in text:
        text = replace_block(text, block(found))
    if HEADLINE[0] in text:
        text = replace_block(text, headline(found), HEADLINE)
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('sweeps', type=Path, nargs='+')
    parser.add_argument('--write', type=Path, nargs='+', metavar='FILE',
                        help='replace the results or headline block in each FILE')
    parser.add_argument('--check', type=Path, nargs='+', metavar='FILE',
                        help='exit 1 naming each FILE whose blocks differ from the runs')
    parser.add_argument('--headline', action='store_true', help='print the short block')
    parser.add_argument('--committed', action='store_true',
                        help='only the runs whose eval.json git tracks (committed or staged)')
    args = parser.parse_args()
    found = results(args.sweeps, args.committed)
    if not args.write and not args.check:
        print(headline(found) if args.headline else block(found), end='')
        return 0
    stale = []
    for path in args.write or args.check:
        text = path.read_text()
        if MARKERS[0] not in text and HEADLINE[0] not in text:
            raise SystemExit(f'{path}: no {MARKERS[0]} or {HEADLINE[0]} block')
        new = rewritten(text, found)
        if args.write:
            path.write_text(new)
        elif new != text:
            stale.append(str(path))
    if stale:
        runs = 'committed runs' if args.committed else 'finished runs'
        flag = ' --committed' if args.committed else ''
        print(f'{", ".join(stale)}: the results blocks differ from the {runs}; run '
              f'`python scripts/results_readme.py {" ".join(map(str, args.sweeps))}{flag} '
              f'--write {" ".join(map(str, args.check))}`', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
